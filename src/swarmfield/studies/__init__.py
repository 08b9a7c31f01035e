"""Many runs: sweeps (`sweep`), seeded world families (`worlds`), trap worlds and the trap
benchmark (`traps`), a run's row of figures and batches of rows over worker processes (`rows`),
planners side by side (`compare`), the paper's experiments (`reproduce`, `report`, `paper`)."""
