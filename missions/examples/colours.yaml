# The paper's figure 2 agent: a vehicle as a bundle of services with internal usage constraints.
#   alpha   emit marker signal   (so powerful that nothing else runs beside it)
#   beta    get video stream     (uses the camera: excludes epsilon and lambda)
#   eta     emit video stream    (heavy on battery current: excludes every other service)
#   epsilon grab single image    (camera; may run with lambda on the same image)
#   lambda  detect object        (camera; may run with epsilon)
#   kappa   a consumable (here, marker charges)
# Lozenges: at most four services at once. Each pairwise exclusion is a colour of capacity 1.
mission: figure-2-agent
origin: {lat: 43.5650, lon: 1.4740, alt: 0}
weights: {time: 1.0, reward: 5.0, cost: 0.5}
map:
  points: {base: [0, 0], site: [120, 40], tower: [60, 150]}
  roads: [[base, site], [site, tower], [base, tower]]
vehicles:
  x1:
    kind: rover
    sysid: 21
    link: udpin://127.0.0.1:14560
    start: base
    speed: 3
    services: {alpha: 1, beta: 1, eta: 1, epsilon: 1, lambda: 1, drive: 1}
    colours:
      lozenge: {capacity: 4, uses: all}
      triangle_eps: {capacity: 1, uses: [beta, epsilon]}
      triangle_lam: {capacity: 1, uses: [beta, lambda]}
      alpha_beta: {capacity: 1, uses: [alpha, beta]}
      alpha_eps: {capacity: 1, uses: [alpha, epsilon]}
      alpha_lam: {capacity: 1, uses: [alpha, lambda]}
      alpha_eta: {capacity: 1, uses: [alpha, eta]}
      eta_beta: {capacity: 1, uses: [eta, beta]}
      eta_eps: {capacity: 1, uses: [eta, epsilon]}
      eta_lam: {capacity: 1, uses: [eta, lambda]}
    consumables: {kappa: 2}
  x2:
    kind: copter
    sysid: 22
    link: udpin://127.0.0.1:14560
    start: base
    speed: 8
    services: {fly: 1, epsilon: 1, beta: 1}
    colours:
      camera: {capacity: 1, uses: [beta, epsilon]}
goals:
  inspect: {all: [photo, detect, stream, mark]}
tasks:
  photo:
    at: site
    recipes:
      - {name: still, needs: {epsilon: 1}, duration: [10, 15], reward: 3, cost: 1}
  detect:
    at: site
    recipes:
      - {name: detect-on-image, needs: {lambda: 1}, duration: [10, 20], reward: 3, cost: 1}
  stream:
    at: site
    recipes:
      - {name: relay-video, needs: {beta: 1, eta: 1}, duration: [20, 30], reward: 4, cost: 2}
      - {name: two-vehicle-video, needs: {beta: 2}, duration: [30, 40], reward: 3, cost: 3}
  mark:
    at: tower
    after: [photo, detect]
    max_latency: 200
    recipes:
      - {name: beacon, needs: {alpha: 1}, duration: [15, 20], reward: 2, cost: 1, consumes: {kappa: 1}}
