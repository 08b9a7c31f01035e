# A moving obstacle: a circle (radius 1.5 m) falls across the formation's path at 3 m/s and
# meets it near x = 15 m. Physical units (metres, seconds): bodies of 0.2 m, 4 m/s, 8 m/s^2.
# The fields see the obstacle where it is at each step; `swarmfield compare` runs this world
# for every planner.
name: example-moving
description: "A circle crossing the path of a three-UAV formation."
sim: {dt: 0.01, t_max: 30, tol: 0.05}
uavs:
  start: [[0, 0], [-1, 1], [-1, -1]]
  gamma: 1
  radius: 0.2
  v_max: 4
  a_max: 8
formation:
  goal: [30, 0]
  offsets: [[0, 0], [1, -1], [1, 1]]
  edges: [[1, 2], [1, 3], [2, 3]]
obstacles:
  - circle: {center: [15, 12], radius: 1.5}
    motion: {velocity: [0, -3]}
planner:
  name: dsa-aapf
  k_att0: 2
  k_rep: 20
  rho0: 4
  h: 2
  tau: 4
  controller: {s: sat, phi: linear}
  separation: {radius: 0.8, gain: 2}
seed: 0
