# The paper's Table 2 as a sweep: the three gain groups of section 4.1 times the three
# direction functions s of Table 1, at the paper's time step (5e-4 s). `swarmfield reproduce
# table2` compares the same nine runs with the published times.
#   swarmfield sweep table2 --out table2-study && swarmfield sweep-table table2-study --by world,planner.controller.s
name: table2
description: "Paper section 4.1, Table 2: three groups x three direction functions."
world: {scenario: [paper-4.1-group1.yaml, paper-4.1-group2.yaml, paper-4.1-group3.yaml]}
grid:
  planner.controller.s: [sign, sat, smooth]
