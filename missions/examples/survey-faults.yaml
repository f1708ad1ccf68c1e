# missions/examples/survey.yaml with a second way to meet, for a copter lost mid-survey
# (tests/integration/test_run_survey.py): two copters map a field around a pond (a hole they do not photograph), a rover sweeps the road
# corridor south of it with its ground camera, then all three meet at the gate. The planner cuts each
# area into pieces and shares them out by each vehicle's footprint and speed (docs/survey.md).
mission: field-survey-faults
origin: {lat: 43.5650, lon: 1.4740, alt: 0}
weights: {time: 1.0, reward: 10.0, cost: 0.1}
map:
  points:
    base: [0, -60]
    west: [0, -25]
    gate: [520, -25]
  roads: [[base, west], [west, gate]]
areas:
  field:
    polygon: [[100, 0], [500, 0], [500, 200], [300, 200], [300, 400], [100, 400]]
    holes: [[[150, 250], [250, 250], [250, 330], [150, 330]]]
  road:
    polygon: [[0, -29], [500, -29], [500, -21], [0, -21]]
    ground: true
vehicles:
  a:
    kind: copter
    sysid: 1
    link: udpin://127.0.0.1:14550
    start: base
    speed: 10
    services: {fly: 1, cam_eo: 1}
    sensors: {cam_eo: {footprint: [60, 45]}}
    consumables: {battery: 900}
  b:
    kind: copter
    sysid: 2
    link: udpin://127.0.0.1:14550
    start: base
    speed: 8
    altitude: 40
    services: {fly: 1, cam_eo: 1}
    # a 1-inch sensor with an 8.8 mm lens at 40 m: 60 m across, 40 m along (QGC's camera calculator)
    sensors:
      cam_eo:
        {sensor_width: 13.2, sensor_height: 8.8, focal_length: 8.8, image_width: 5472, image_height: 3648, altitude: 40}
    consumables: {battery: 900}
  c:
    kind: rover
    sysid: 3
    link: udpin://127.0.0.1:14550
    start: base
    speed: 4
    services: {drive: 1, cam_ground: 1}
    sensors: {cam_ground: {footprint: [5, 4]}}
goals:
  mapped: {all: [map_field, sweep_road, meet]}
tasks:
  map_field:
    survey: {area: field, service: cam_eo, overlap: {side: 0.2, front: 0.3}}
    recipes: [{name: eo, needs: {fly: 1, cam_eo: 1}, reward: 10, consumes: {battery: 1}}]
  sweep_road:
    survey: {area: road, service: cam_ground, overlap: {side: 0.2, front: 0.3}, angle: 90, pieces: 1, turnaround: 2}
    recipes: [{name: ground, needs: {drive: 1, cam_ground: 1}, reward: 5}]
  meet:
    at: gate
    after: [map_field, sweep_road]
    recipes:
      - {name: meet, needs: {fly: 2, drive: 1}, duration: [10, 10], reward: 5, consumes: {battery: 10}}
      # a copter lost: the other and the rover still meet
      - {name: meet-one-copter, needs: {fly: 1, drive: 1}, duration: [10, 10], reward: 4, consumes: {battery: 10}}
