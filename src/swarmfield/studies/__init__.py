"""Many runs: sweeps (`sweep`), seeded world families (`worlds`), trap worlds and benchmark
rows (`traps`), planners side by side (`compare`), the paper's experiments (`reproduce`,
`report`, `paper`)."""
