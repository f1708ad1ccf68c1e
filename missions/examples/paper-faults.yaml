# The paper's mission, shaped so that `gcs run` can exercise each execution case of the paper
# against stub vehicles (tests/integration/test_run_*.py); see paper.yaml for the original.
# Differences, and why:
# - the ford-ridge road is open (blocked at run time by a BlockedWay fault: case 4), and a
#   ford-bridge road gives the rovers a way round once it is;
# - the rovers' road from the ridge to the goal winds (400 m): the copters have slack before the
#   rendezvous, so a repair can switch the stereo picture to the slower EO recipe locally (case 1);
# - the alignment at the ford is required, with a latest start: the paper's p7, whose late
#   theodolite is replaced by the GNSS recipe (case 2);
# - the rendezvous can be met by one copter and both rovers, so that losing a copter leaves a plan
#   to reallocate its tasks to (case 3).
mission: stereo-survey-faults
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
    - [ridge, goal, 400]
    - [ford, goal, 420]
    - [ford, bridge]
  blocked: []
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
  survey: {all: [reach_ridge, scout, align, stereo, rendezvous]}
  extras: {any: [relay]}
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
    max_latency: 400
    window: {start: [0, 130]}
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
      - {name: meet-short, needs: {fly: 1, drive: 2}, duration: [10, 20], reward: 3, cost: 1, consumes: {battery: 20}}
events:
  - {name: camera-loss, kind: identified, affects: {service: cam_ir}}
reactions: {copter: BRAKE, rover: HOLD}
