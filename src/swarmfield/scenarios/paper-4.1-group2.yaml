# Paper section 4.1, formation reconfiguration around one circular obstacle, Group 2 (k_att0 = 38, k_rep = 10, phi = 2|z|^0.5).
# The direction function s is chosen at run time: --set planner.controller.s=sign|sat|smooth
# (sat by default). The paper gives neither the obstacle radius nor rho0; we use R = 0.5 and
# rho0 = 3 from section 4.3. dt = 5.0e-4, the paper's own step (every published time is a
# multiple of it); `swarmfield reproduce table2` also runs every case at dt/10.
name: paper-4.1-group2
description: "Paper 4.1, Group 2 (k_att0 = 38, k_rep = 10, phi = 2|z|^0.5)."
sim: {dt: 5.0e-4, t_max: 3.0, tol: 0.01}
uavs:
  start: [[1, 11], [1, 16], [1, 4], [1, 21], [1, 1]]   # UAV 1 is the leader
  gamma: [1, 3, 5, 3, 3]
formation:
  goal: [50, 11]                                         # the leader target X_g1
  offsets: [[0, 0], [1, -1], [1, 1], [2, -2], [2, 2]]    # D_i of eq. 2, leader first
  edges: [[1, 2], [1, 4], [1, 5], [2, 3], [3, 4], [4, 5]]  # Figure 12, 1-based
obstacles:
  - {circle: {center: [25, 11], radius: 0.5}}
planner:
  name: aapf
  k_att0: 38
  k_rep: 10
  rho0: 3
  alpha: 0.2
  b: 0.9
  rho_g: 0.2
  h: [13, 1.7, 1.7, 1.7, 1.7]
  tau: [27, 4, 4, 4, 4]
  safety: null  # the paper's method, unfiltered (the filter is on in the world families)
  guidance: null  # the paper's field alone (guidance is on in the world families)
  controller: {s: sat, phi: finite-time}
seed: 0
