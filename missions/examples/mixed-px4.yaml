# A mixed fleet: a PX4 quad (PX4 SITL SIH, instance 0: sysid 1, sends to udp 14550) photographs the ridge
# while an ArduPilot rover (ArduRover SITL, instance 0: tcp 5760) drops a marker at the ford; then they meet
# at the goal. The origin is PX4 SIH's home (it puts every instance there). `gcs demo --px4` starts both.
mission: mixed-px4
origin: {lat: 47.397742, lon: 8.545594, alt: 0}
weights: {time: 1.0, reward: 10.0, cost: 0.1}
map:
  points: {base: [0, 0], ford: [12, 4], ridge: [10, 25], goal: [24, 14]}
  roads: [[base, ford], [ford, goal], [base, goal]]
vehicles:
  q: {kind: copter, sysid: 1, link: "udpin://127.0.0.1:14550", firmware: px4, start: base, speed: 4, altitude: 6,
      services: {fly: 1, cam_ir: 1}}
  c: {kind: rover, sysid: 1, link: "tcp://127.0.0.1:5760", firmware: ardupilot, start: base, speed: 2,
      services: {drive: 1, marker: 1}}
goals:
  g: {all: [photo, meet]}
tasks:
  photo:
    at: ridge
    recipes: [{name: ir, needs: {cam_ir: 1}, duration: [3, 3], reward: 5, cost: 1}]
  mark:
    at: ford
    optional: true
    recipes: [{name: drop, needs: {marker: 1}, duration: [10, 10], reward: 5, cost: 1}]
  meet:
    at: goal
    after: [photo, mark]
    recipes: [{name: meet, needs: {fly: 1, drive: 1}, duration: [3, 3], reward: 5, cost: 1}]
