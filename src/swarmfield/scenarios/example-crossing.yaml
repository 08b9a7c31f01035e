# A crossing: the V of example-open with every follower starting on the far side of its slot
# (left and right swapped), so the followers' paths cross each other and the leader's, with
# no obstacle to blame. Physical units: bodies of 0.2 m, 4 m/s, 8 m/s^2.
# `swarmfield compare` runs this world for every planner.
name: example-crossing
description: "Followers start mirrored across the formation's axis: every path crosses."
sim: {dt: 0.01, t_max: 40, tol: 0.05}
uavs:
  start: [[0, 0], [-2, 2], [-2.3, -2], [-4, 4], [-4.3, -4]]
  gamma: 1
  radius: 0.2
  v_max: 4
  a_max: 8
formation:
  goal: [20, 0]
  offsets: [[0, 0], [2, 2], [2, -2], [4, 4], [4, -4]]
  edges: [[1, 2], [1, 3], [2, 4], [3, 5], [2, 3]]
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
