"""The loop: the numpy loop, the specification of every run (`loop`), the same loop compiled
with numba (`compiled`), and `simulate` / `simulate_batch`, which choose between them
(`simulate`)."""
