# The trap benchmark as a sweep: apf, plain SA-APF and DSA-AAPF on 200 seeded U-shaped trap
# worlds (seed 0), five UAVs; the rows equal `swarmfield bench traps --n 200`'s.
#   swarmfield sweep traps --out traps-study
name: traps
description: "Three planners on 200 generated U-shaped traps (the trap benchmark)."
world: {family: traps, worlds: 200, seed: 0, params: {uavs: 5}}
planners: [apf, sa-apf, dsa-aapf]
