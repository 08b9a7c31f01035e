# Paper section 4.3, second test: escape from a bottom-open semi-enclosed obstacle.
# The U is ours: 23 circles of radius 0.5, 0.8 apart, along x = 4 and x = 10 from y = 5 to 10
# and along y = 10 between them; open toward y < 5. The leader's straight line from (1, 1) to
# the goal (13, 12) enters through the opening and meets the right wall below the top corner.
# Parameters as the first test with theta0 = 2 pi / 5 (72 degrees) and the printed starts.
name: paper-4.3-bottom-open
description: "Paper 4.3: escape from a bottom-open U of circles (our geometry)."
sim: {dt: 1.0e-4, t_max: 3.0, tol: 0.01, max_step: 0.5}
uavs:
  start: [[1, 1], [1, 3], [1, 2], [1, 2], [1, 0]]
  gamma: [1, 3, 5, 3, 3]
formation:
  goal: [13, 12]
  offsets: [[0, 0], [1, -1], [1, 1], [2, -2], [2, 2]]
  edges: [[1, 2], [1, 4], [1, 5], [2, 3], [3, 4], [4, 5]]
obstacles:
  - {circle: {center: [4, 5], radius: 0.5}}
  - {circle: {center: [4, 5.714], radius: 0.5}}
  - {circle: {center: [4, 6.429], radius: 0.5}}
  - {circle: {center: [4, 7.143], radius: 0.5}}
  - {circle: {center: [4, 7.857], radius: 0.5}}
  - {circle: {center: [4, 8.571], radius: 0.5}}
  - {circle: {center: [4, 9.286], radius: 0.5}}
  - {circle: {center: [4, 10], radius: 0.5}}
  - {circle: {center: [4.75, 10], radius: 0.5}}
  - {circle: {center: [5.5, 10], radius: 0.5}}
  - {circle: {center: [6.25, 10], radius: 0.5}}
  - {circle: {center: [7, 10], radius: 0.5}}
  - {circle: {center: [7.75, 10], radius: 0.5}}
  - {circle: {center: [8.5, 10], radius: 0.5}}
  - {circle: {center: [9.25, 10], radius: 0.5}}
  - {circle: {center: [10, 10], radius: 0.5}}
  - {circle: {center: [10, 9.286], radius: 0.5}}
  - {circle: {center: [10, 8.571], radius: 0.5}}
  - {circle: {center: [10, 7.857], radius: 0.5}}
  - {circle: {center: [10, 7.143], radius: 0.5}}
  - {circle: {center: [10, 6.429], radius: 0.5}}
  - {circle: {center: [10, 5.714], radius: 0.5}}
  - {circle: {center: [10, 5], radius: 0.5}}
planner:
  name: dsa-aapf
  k_att0: 3
  k_rep: 3
  rho0: 3
  alpha: 0.2
  b: 0.9
  rho_g: 0.2
  h: [40, 4, 4, 4, 4]
  tau: [27, 4, 4, 4, 4]
  safety: null  # the paper's method, unfiltered (the filter is on in the world families)
  guidance: null  # the paper's field alone (guidance is on in the world families)
  controller: {s: sat, phi: fixed-time}
  # The paper detects a trap once the UAV is stuck in it (its Fig. 21 shows the leader inside
  # the U); swarmfield's default looks ahead and turns before the U (docs/escape.md).
  escape: {t0: 10, beta: 0.99, c: 1.28, theta0: 72, detection: stall}
seed: 0
