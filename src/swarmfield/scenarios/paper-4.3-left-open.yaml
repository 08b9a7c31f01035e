# Paper section 4.3, first test: escape from a left-open semi-enclosed obstacle.
# The U is ours (the paper gives only the circle radius 0.5 and rho0 = 3): 24 circles of radius
# 0.5, 0.8 apart so the walls have no gaps, along y = 3 and y = 10 from x = 4 to 9 and along
# x = 9 between them; open toward x < 4. The leader's straight line from (1, 2) to the goal
# (13, 12) enters the opening and meets the back wall, where the field has a local minimum.
# Parameters as printed: h = (40, 4, 4, 4, 4), tau_2..5 = 4 (tau_1 = 27, not given, as in 4.1),
# T0 = 10, beta = 0.99, c = 1.28, theta0 = 4 pi / 9 (80 degrees). The step cap (max_step) keeps
# one step of the strong fields shorter than a wall is thick; nothing else keeps a UAV out.
# The paper's duplicate start positions (UAVs 2 and 4, 3 and 5) are kept.
name: paper-4.3-left-open
description: "Paper 4.3: escape from a left-open U of circles (our geometry)."
sim: {dt: 1.0e-4, t_max: 3.0, tol: 0.01, max_step: 0.5}
uavs:
  start: [[1, 2], [0, 7], [0, 5], [0, 7], [0, 5]]
  gamma: [1, 3, 5, 3, 3]
formation:
  goal: [13, 12]
  offsets: [[0, 0], [1, -1], [1, 1], [2, -2], [2, 2]]
  edges: [[1, 2], [1, 4], [1, 5], [2, 3], [3, 4], [4, 5]]
obstacles:
  - {circle: {center: [4, 3], radius: 0.5}}
  - {circle: {center: [4.714, 3], radius: 0.5}}
  - {circle: {center: [5.429, 3], radius: 0.5}}
  - {circle: {center: [6.143, 3], radius: 0.5}}
  - {circle: {center: [6.857, 3], radius: 0.5}}
  - {circle: {center: [7.571, 3], radius: 0.5}}
  - {circle: {center: [8.286, 3], radius: 0.5}}
  - {circle: {center: [9, 3], radius: 0.5}}
  - {circle: {center: [9, 3.778], radius: 0.5}}
  - {circle: {center: [9, 4.556], radius: 0.5}}
  - {circle: {center: [9, 5.333], radius: 0.5}}
  - {circle: {center: [9, 6.111], radius: 0.5}}
  - {circle: {center: [9, 6.889], radius: 0.5}}
  - {circle: {center: [9, 7.667], radius: 0.5}}
  - {circle: {center: [9, 8.444], radius: 0.5}}
  - {circle: {center: [9, 9.222], radius: 0.5}}
  - {circle: {center: [9, 10], radius: 0.5}}
  - {circle: {center: [8.286, 10], radius: 0.5}}
  - {circle: {center: [7.571, 10], radius: 0.5}}
  - {circle: {center: [6.857, 10], radius: 0.5}}
  - {circle: {center: [6.143, 10], radius: 0.5}}
  - {circle: {center: [5.429, 10], radius: 0.5}}
  - {circle: {center: [4.714, 10], radius: 0.5}}
  - {circle: {center: [4, 10], radius: 0.5}}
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
  escape: {t0: 10, beta: 0.99, c: 1.28, theta0: 80, detection: stall}
seed: 0
