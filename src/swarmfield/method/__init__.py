"""What the paper and its baselines compute: the potential fields (`fields`), the Table 1
controllers (`control`), the escape from local minima (`escape`), the planner contract
(`contract`), the planners by name (`planners`, `orca`) and the safety filter under them
(`safety`)."""
