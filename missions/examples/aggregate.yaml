# A vehicle is a bundle of services (the paper's "service aggregate"): copter a photographs the hill
# with its IR camera while, from 40 s, it relays the rover's radio from the same spot. The two tasks
# overlap in part, so a's token forks into two lanes in the plan net and joins when both are done
# (`gcs hierarchy` shows the parallel); its items serve both tasks between the two holds they share.
mission: service-aggregate
origin: {lat: 43.5650, lon: 1.4740, alt: 0}
map:
  points:
    base: [0, 0]
    hill: [250, 120]
  roads:
    - [base, hill]
vehicles:
  a:
    kind: copter
    sysid: 1
    link: udpin://127.0.0.1:14550
    start: base
    speed: 10
    services: {fly: 1, cam_ir: 1, radio: 1}
    colours:
      power: {capacity: 2, uses: all}
  c:
    kind: rover
    sysid: 3
    link: udpin://127.0.0.1:14550
    start: base
    speed: 4
    services: {drive: 1, radio: 1}
goals:
  survey: {all: [photo, relay, sample]}
tasks:
  photo:
    at: hill
    window: {start: [30, 30]}
    recipes:
      - {name: ir-scan, needs: {cam_ir: 1}, duration: [40, 40], reward: 3, cost: 1}
  relay:
    at: hill
    window: {start: [50, 50]}
    recipes:
      - {name: radio-relay, needs: {radio: 1}, duration: [40, 40], reward: 2, cost: 0.5}
  sample:
    at: hill
    after: [photo]
    recipes:
      - {name: soil-sample, needs: {drive: 1}, duration: [20, 30], reward: 2, cost: 1}
