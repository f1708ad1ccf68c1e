# A copter and a rover team mission for ArduPilot SITL as shipped (../shared/ardupilot-sitl): instance 0
# (ArduCopter, TCP 5760) and instance 1 (ArduRover, TCP 5770), both with ArduPilot's default MAV_SYSID 1
# (one vehicle per link), at SITL's default home (CMAC). docs/real-firmware.md runs it.
# The copter photographs the ridge while the rover drops a marker at the ford; then they meet at the goal.
mission: sitl-team
origin: {lat: -35.363262, lon: 149.165237, alt: 584}
weights: {time: 1.0, reward: 10.0, cost: 0.1}
map:
  points: {base: [0, 0], ford: [60, 20], ridge: [90, 110], goal: [140, 60]}
  roads: [[base, ford], [ford, goal], [ford, ridge], [ridge, goal]]
vehicles:
  a:
    kind: copter
    sysid: 1
    link: tcp://127.0.0.1:5760
    start: base
    speed: 8
    altitude: 20
    services: {fly: 1, cam_ir: 1}
  c:
    kind: rover
    sysid: 1
    link: tcp://127.0.0.1:5770
    start: base
    speed: 4
    services: {drive: 1, marker: 1}
goals:
  survey: {all: [photo, mark, meet]}
tasks:
  photo:
    at: ridge
    recipes:
      - {name: ir, needs: {cam_ir: 1}, duration: [12, 15], reward: 5, cost: 1}
  mark:
    at: ford
    recipes:
      - {name: drop, needs: {marker: 1}, duration: [8, 10], reward: 5, cost: 1}
  meet:
    at: goal
    after: [photo, mark]
    recipes:
      - {name: meet, needs: {fly: 1, drive: 1}, duration: [5, 8], reward: 5, cost: 1}
