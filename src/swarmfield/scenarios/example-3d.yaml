# A 3D example: the five-UAV formation of section 4 lifted into 3D (the V tilted out of the
# horizontal plane), climbing from z = 0 to z = 6 past four spheres of radius 0.8. Parameters
# as 4.1 Group 3 with the direction-preserving form of eq. 19, which treats x, y and z alike.
name: example-3d
description: "3D formation flight past four spheres."
sim: {dt: 1.0e-4, t_max: 3.0, tol: 0.01}
uavs:
  start: [[1, 11, 0], [1, 16, 1], [1, 4, 1], [1, 21, 2], [1, 1, 2]]
  gamma: [1, 3, 5, 3, 3]
formation:
  goal: [50, 11, 6]
  offsets: [[0, 0, 0], [1, -1, 0.5], [1, 1, 0.5], [2, -2, 1], [2, 2, 1]]
  edges: [[1, 2], [1, 4], [1, 5], [2, 3], [3, 4], [4, 5]]
obstacles:
  - {sphere: {center: [15, 11, 1.5], radius: 0.8}}
  - {sphere: {center: [25, 10, 3], radius: 0.8}}
  - {sphere: {center: [25, 13, 3.5], radius: 0.8}}
  - {sphere: {center: [37, 11, 4.5], radius: 0.8}}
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
  controller: {s: sat, phi: fixed-time, mode: direction}
seed: 0
