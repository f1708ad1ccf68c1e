# The paper's repair cases (Bonnet-Torrès & Tessier 2006, examples 3-5) on the stereo-survey map.
# Case 1: rover d takes a ground picture at the ford with its IR camera; the camera fails during
#   the task, and d finishes it with its EO camera (another recipe of the same task, less reward).
# Case 2: rovers c and d line in at the ford (c's theodolite on d's marker) within a time window;
#   when c is late and misses the window, their subteam replaces the recipe: d alone does a
#   slower, costlier GNSS alignment instead.
# Copter e is a spare: when a copter is lost, its tasks go to e.
# Later tasks are unaffected in both cases: the team meets at the goal in the pickup slot (not
#   before 300 s) and the latencies leave room.
mission: stereo-survey-repair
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
    services: {fly: 1, cam_eo: 1, radio: 1}
    colours:
      camera: {capacity: 1, uses: [cam_eo]}
    consumables: {battery: 900}
  b:
    kind: copter
    sysid: 2
    link: udpin://127.0.0.1:14550
    start: base
    speed: 10
    services: {fly: 1, cam_eo: 1, radio: 1}
    colours:
      camera: {capacity: 1, uses: [cam_eo]}
    consumables: {battery: 900}
  c:
    kind: rover
    sysid: 3
    link: udpin://127.0.0.1:14550
    start: base
    speed: 4
    services: {drive: 1, radio: 1, theodolite: 1}
    colours:
      # the theodolite and the radio share one power line: one at a time
      power: {capacity: 1, uses: all}
  d:
    kind: rover
    sysid: 4
    link: udpin://127.0.0.1:14550
    start: base
    speed: 4
    services: {drive: 1, cam_ir: 1, cam_eo: 1, radio: 1, marker: 1}
    colours:
      camera: {capacity: 1, uses: [cam_ir, cam_eo]}
  e:
    kind: copter
    sysid: 5
    link: udpin://127.0.0.1:14550
    start: base
    speed: 10
    services: {fly: 1, cam_eo: 1, radio: 1}
    colours:
      camera: {capacity: 1, uses: [cam_eo]}
    consumables: {battery: 900}
goals:
  survey: {all: [scout, stereo, picture, align, rendezvous]}
tasks:
  scout:
    at: hill
    window: {start: [0, 300]}
    recipes:
      - {name: scout-eo, needs: {fly: 1, cam_eo: 1}, duration: [25, 40], reward: 3, cost: 1, consumes: {battery: 40}}
  stereo:
    at: ridge
    max_latency: 300
    recipes:
      - {name: stereo-eo, needs: {cam_eo: 2}, duration: [40, 60], reward: 7, cost: 1, consumes: {battery: 45}}
  picture:
    at: ford
    max_latency: 300
    recipes:
      - {name: picture-ir, needs: {cam_ir: 1}, duration: [20, 30], reward: 6, cost: 1}
      - {name: picture-eo, needs: {cam_eo: 1}, duration: [25, 40], reward: 4, cost: 1}
  align:
    at: ford
    max_latency: 400
    window: {start: [0, 120]}
    recipes:
      - {name: theodolite, needs: {theodolite: 1, marker: 1}, duration: [20, 30], reward: 3, cost: 1}
      - {name: gnss-align, needs: {drive: 1, radio: 1}, duration: [60, 90], reward: 3, cost: 5}
  rendezvous:
    at: goal
    after: [scout, stereo, picture, align]
    window: {start: [300, 900]}
    recipes:
      - {name: meet, needs: {fly: 2, drive: 2}, duration: [10, 20], reward: 5, cost: 1, consumes: {battery: 20}}
events:
  - {name: ir-loss, kind: identified, affects: {vehicle: d, service: cam_ir}}
reactions: {copter: BRAKE, rover: HOLD}
