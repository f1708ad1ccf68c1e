# The paper's experiment (missions/examples/paper.yaml) inside a geofence: the copters must stay within the
# survey area and keep out of the village on the straight line from the base to the ridge, so they fly
# round it by the bridge; two rally points to return to instead of the base.
mission: fenced-survey
origin: {lat: 43.5650, lon: 1.4740, alt: 0}
weights: {time: 1.0, reward: 10.0, cost: 0.1}
map:
  points:
    base: [0, 0]
    ford: [300, 50]
    bridge: [200, 250]
    ridge: [420, 260]
    hill: [250, 420]
    goal: [600, 300]
  roads:
    - [base, ford]
    - [ford, ridge]
    - [base, bridge]
    - [bridge, ridge, 260]
    - [ridge, goal]
    - [ford, goal, 420]
  blocked: [[ford, ridge]]
vehicles:
  a:
    kind: copter
    sysid: 1
    link: udpin://127.0.0.1:14550
    start: base
    speed: 10
    services: {fly: 1, cam_ir: 1, cam_eo: 1, radio: 1}
    colours:
      camera: {capacity: 1, uses: [cam_ir, cam_eo]}
      power: {capacity: 3, uses: all}
    consumables: {battery: 900}
  b:
    kind: copter
    sysid: 2
    link: udpin://127.0.0.1:14550
    start: base
    speed: 10
    services: {fly: 1, cam_ir: 1, cam_eo: 1, radio: 1}
    colours:
      camera: {capacity: 1, uses: [cam_ir, cam_eo]}
      power: {capacity: 3, uses: all}
    consumables: {battery: 900}
  c:
    kind: rover
    sysid: 3
    link: udpin://127.0.0.1:14550
    start: base
    speed: 4
    services: {drive: 1, marker: 1, radio: 1, theodolite: 1}
    colours:
      # the marker beacon draws so much current that nothing else runs beside it
      power: {capacity: 1, uses: all}
  d:
    kind: rover
    sysid: 4
    link: udpin://127.0.0.1:14550
    start: base
    speed: 4
    services: {drive: 1, cam_ir: 1, cam_eo: 1, radio: 1}
    colours:
      camera: {capacity: 1, uses: [cam_ir, cam_eo]}
goals:
  survey: {all: [reach_ridge, scout, stereo, rendezvous]}
  extras: {any: [relay, align]}
tasks:
  reach_ridge:
    at: ridge
    recipes:
      - {name: ground-reach, needs: {drive: 2}, duration: [5, 10], reward: 2, cost: 1}
  scout:
    at: hill
    window: {start: [0, 300]}
    recipes:
      - {name: scout-ir, needs: {fly: 1, cam_ir: 1}, duration: [20, 30], reward: 4, cost: 1, consumes: {battery: 30}}
      - {name: scout-eo, needs: {fly: 1, cam_eo: 1}, duration: [25, 40], reward: 3, cost: 1, consumes: {battery: 40}}
  align:
    at: ford
    optional: true
    max_latency: 400
    recipes:
      - {name: theodolite, needs: {theodolite: 1}, duration: [20, 30], reward: 3, cost: 1}
      - {name: gnss-align, needs: {drive: 1, radio: 1}, duration: [60, 90], reward: 3, cost: 5}
  stereo:
    at: ridge
    after: [reach_ridge]
    max_latency: 120
    window: {start: [0, 900], end: [0, 1200]}
    recipes:
      - {name: stereo-ir, needs: {cam_ir: 2}, duration: [30, 45], reward: 10, cost: 2, consumes: {battery: 45}}
      - {name: stereo-eo, needs: {cam_eo: 2}, duration: [40, 60], reward: 7, cost: 1}
  relay:
    at: ridge
    optional: true
    after: [reach_ridge]
    recipes:
      - {name: radio-relay, needs: {radio: 1}, duration: [30, 40], reward: 2, cost: 0.5}
  rendezvous:
    at: goal
    after: [stereo, scout]
    recipes:
      - {name: meet, needs: {fly: 2, drive: 2}, duration: [10, 20], reward: 5, cost: 1, consumes: {battery: 20}}
events:
  - {name: camera-loss, kind: identified, affects: {service: cam_ir}}
reactions: {copter: BRAKE, rover: HOLD}
geofence:
  - inclusion: true                    # the survey area: stay inside
    polygon: [[43.56410, 1.47276], [43.56410, 1.48268], [43.56967, 1.48268], [43.56967, 1.47276]]
  - inclusion: false                   # the village: keep out
    circle: {center: [43.56617, 1.47660], radius: 40}
rally:
  - [43.56520, 1.47430, 30]            # lat, lon, alt (m above home)
  - {at: hill, alt: 40}                # or a point of the map
