# Paper section 4.2, formation flight through a field of circular obstacles.
# The paper does not give its layout; this one is ours: ten circles of radius 0.5 between the
# start (x = 1) and the goal (x = 50), four of them on the leader's straight line (y = 11) and
# three pairs forming gates 4-5 units wide, so every UAV is deflected several times. Everything
# else is kept from 4.1, Group 3 with the paper's chosen controller (sat, fixed-time), and its
# time step 5e-4 (`swarmfield reproduce complex` also runs dt/10).
name: paper-4.2-complex
description: "Paper 4.2: ten circular obstacles between start and goal (our layout)."
sim: {dt: 5.0e-4, t_max: 3.0, tol: 0.01}
uavs:
  start: [[1, 11], [1, 16], [1, 4], [1, 21], [1, 1]]
  gamma: [1, 3, 5, 3, 3]
formation:
  goal: [50, 11]
  offsets: [[0, 0], [1, -1], [1, 1], [2, -2], [2, 2]]
  edges: [[1, 2], [1, 4], [1, 5], [2, 3], [3, 4], [4, 5]]
obstacles:
  - {circle: {center: [10, 11], radius: 0.5}}
  - {circle: {center: [15, 9], radius: 0.5}}
  - {circle: {center: [15, 13], radius: 0.5}}
  - {circle: {center: [20, 11], radius: 0.5}}
  - {circle: {center: [25, 8.5], radius: 0.5}}
  - {circle: {center: [25, 13.5], radius: 0.5}}
  - {circle: {center: [30, 11], radius: 0.5}}
  - {circle: {center: [35, 9.5], radius: 0.5}}
  - {circle: {center: [35, 12.5], radius: 0.5}}
  - {circle: {center: [40, 11], radius: 0.5}}
planner:
  name: aapf
  k_att0: 3
  k_rep: 3
  rho0: 3
  alpha: 0.2
  b: 0.9
  rho_g: 0.2
  h: [13, 1.7, 1.7, 1.7, 1.7]
  tau: [27, 4, 4, 4, 4]
  safety: null  # the paper's method, unfiltered (the filter is on in the world families)
  guidance: null  # the paper's field alone (guidance is on in the world families)
  controller: {s: sat, phi: fixed-time}
seed: 0
