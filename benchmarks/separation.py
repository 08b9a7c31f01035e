"""UAV-UAV separation at scale: ``python benchmarks/separation.py [--repeats N] [--quick]``.

Prints, for n UAVs among 10 circles on ``benchmarks/scale.py``'s worlds (50 steps a run,
set-up included, the compiled engine), the median UAV-steps per second without and with
``planner.separation: {radius: 0.5, gain: 1}`` and their ratio, all measured in this run; and
the numpy engine with separation at the smallest n, for the same ratio. The separation's pairs
come from a sweep along x ([`swarmfield.engine.compiled.fields.near_pairs`][]), so its cost should
grow with the pairs near each other, not with n squared.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from scale import median_time, world

SEPARATION = {"radius": 0.5, "gain": 1.0}
STEPS = 50


def rate(n: int, separation: dict | None, engine: str, repeats: int) -> float:
    """Median UAV-steps per second of one world in ``engine``."""
    from swarmfield.engine.simulate import simulate
    from swarmfield.model.scenario import scenario_from_dict

    data = world(n, 10, STEPS)
    data["planner"]["separation"] = separation
    data["sim"]["engine"] = engine
    sc = scenario_from_dict(data)
    steps = simulate(sc).steps  # the first run loads the compiled code
    return n * steps / median_time(lambda: simulate(sc), repeats)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--quick", action="store_true", help="n up to 10,000")
    args = parser.parse_args()
    if args.repeats < 1:
        parser.error("--repeats must be at least 1")
    sizes = (1_000, 10_000) if args.quick else (1_000, 10_000, 100_000)
    print(f"separation {SEPARATION}, m = 10, {STEPS} steps, medians of {args.repeats}")
    print(f"{'n':>8} {'without':>10} {'with':>10} {'without/with':>13}")
    for n in sizes:
        plain = rate(n, None, "compiled", args.repeats)
        sep = rate(n, SEPARATION, "compiled", args.repeats)
        print(f"{n:>8} {plain:>10.3g} {sep:>10.3g} {plain / sep:>12.2f}x", flush=True)
    spec = rate(sizes[0], SEPARATION, "numpy", args.repeats)
    fast = rate(sizes[0], SEPARATION, "compiled", args.repeats)
    print(f"n = {sizes[0]:,} with separation: numpy {spec:.3g}, compiled {fast:.3g} UAV-steps/s "
          f"({fast / spec:.1f}x)")  # fmt: skip


if __name__ == "__main__":
    try:
        main()
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        raise SystemExit(130) from None
