# An open field: a five-UAV V formation flies 40 m east past five scattered circles (radii
# 1-2 m). Physical units (metres, seconds): bodies of 0.2 m, 4 m/s, 8 m/s^2.
# `swarmfield compare` runs this world for every planner.
name: example-open
description: "A V of five UAVs across a sparse field of circles."
sim: {dt: 0.01, t_max: 40, tol: 0.05}
uavs:
  start: [[0, 0], [-2, -2], [-2, 2], [-4, -4], [-4, 4]]
  gamma: 1
  radius: 0.2
  v_max: 4
  a_max: 8
formation:
  goal: [40, 0]
  offsets: [[0, 0], [2, 2], [2, -2], [4, 4], [4, -4]]
  edges: [[1, 2], [1, 3], [2, 4], [3, 5], [2, 3]]
obstacles:
  - circle: {center: [10, 3], radius: 1.5}
  - circle: {center: [16, -4], radius: 2}
  - circle: {center: [22, 1], radius: 1}
  - circle: {center: [28, 5], radius: 1.5}
  - circle: {center: [31, -2.5], radius: 1.2}
planner:
  name: dsa-aapf
  k_att0: 2
  k_rep: 20
  rho0: 4
  h: 2
  tau: 4
  controller: {s: sat, phi: linear}
  separation: {radius: 2.2, gain: 400}
seed: 0
