"""What a scenario is: the validated scenario file (`sections`, `scenario`), obstacles and
their geometry (`geometry`, `culling`, `motion`), the formation and its graph (`formation`,
`topology`), UAV bodies (`bodies`), vehicle limits (`vehicle`) and the scenario reference page
generated from the sections (`reference`). Imports only `io` and `errors`; the checks of the
layers above reach validation through `registry`."""
