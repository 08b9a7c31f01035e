# A 3D trap: a box-shaped cup open toward -x (interior x 4-8, y 7.5-12.5, z 2.5-7.5; walls
# 0.5 thick), with the goal behind its closed end. The straight way from the start runs into
# the cup; dsa-aapf turns its escape force in the plane spanned by F_att and F_rep.
name: example-3d-trap
description: "3D formation escaping a box-shaped cup open on one side."
sim: {dt: 1.0e-4, t_max: 3.0, tol: 0.01, max_step: 0.5}
uavs:
  start: [[1, 10, 5], [0, 11, 5.5], [0, 9, 5.5], [-1, 12, 6], [-1, 8, 6]]
  gamma: [1, 3, 5, 3, 3]
formation:
  goal: [14, 10.5, 5.5]
  offsets: [[0, 0, 0], [1, -1, -0.5], [1, 1, -0.5], [2, -2, -1], [2, 2, -1]]
  edges: [[1, 2], [1, 4], [1, 5], [2, 3], [3, 4], [4, 5]]
obstacles:
  - {box: {min: [8, 7, 2], max: [8.5, 13, 8]}}       # closed end
  - {box: {min: [4, 7, 2], max: [8, 7.5, 8]}}        # side walls
  - {box: {min: [4, 12.5, 2], max: [8, 13, 8]}}
  - {box: {min: [4, 7.5, 2], max: [8, 12.5, 2.5]}}   # floor and lid
  - {box: {min: [4, 7.5, 7.5], max: [8, 12.5, 8]}}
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
  controller: {s: sat, phi: fixed-time, mode: direction}
  escape: {t0: 10, beta: 0.99, c: 1.28, theta0: 80}
seed: 0
