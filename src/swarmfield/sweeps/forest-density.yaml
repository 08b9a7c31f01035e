# Success and time against obstacle density: apf, dsa-aapf and orca in 10 seeded forests at
# each of four densities (obstacles per 100 m^2), a five-UAV V, with the family's defaults
# (safety filter, guidance, cruise controller).
#   swarmfield sweep forest-density --out forest && swarmfield sweep-plot forest --x family.density
name: forest-density
description: "Three planners in random forests of rising density."
world: {family: forest, worlds: 10, seed: 0, params: {uavs: 5, shape: v}}
planners: [apf, dsa-aapf, orca]
grid:
  family.density: [1.0, 2.0, 3.0, 5.0]
