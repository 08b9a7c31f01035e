name: paper-4.1-group3-sat
sim: {dt: 0.0005, t_max: 3.0, tol: 0.01}
uavs:
  start: [[1, 11], [1, 16], [1, 4], [1, 21], [1, 1]]   # UAV 1 is the leader
  gamma: [1, 3, 5, 3, 3]
formation:
  goal: [50, 11]                                        # the leader's target X_g1
  offsets: [[0, 0], [1, -1], [1, 1], [2, -2], [2, 2]]   # D_i of eq. 2, leader first
  edges: [[1, 2], [1, 4], [1, 5], [2, 3], [3, 4], [4, 5]]  # 1-based, undirected
obstacles:
  - {circle: {center: [25, 11], radius: 0.5}}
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
  controller: {s: sat, phi: fixed-time}
seed: 0
