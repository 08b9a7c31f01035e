"""Writing a run folder at scale: ``python benchmarks/run_out.py [--repeats N] [--steps S]``.

Builds ``scale.world(1000, 1000, S)`` (1,000 UAVs among 1,000 circles, ``S`` steps, default
1,000) with every step recorded (``sim.record_every = 1``, the default), writes it as a
scenario file and prints, all medians over ``--repeats`` runs:

1. the wall time of ``swarmfield run FILE --out DIR`` in a subprocess (start-up, imports and
   loading the compiled engine included);
2. in this process, each stage of that command: reading and validating the scenario, the
   simulation, the figures of merit (`swarmfield.results.metrics.summary`, through
   ``Result.summary``, which keeps them for ``Result.write``), and the three files of
   `swarmfield.results.result.Result.write` one by one (``result.npz``, ``summary.json``,
   the ``scenario.yaml`` write-back), then ``Result.write`` whole as a check.

Compare figures of one run of this script: the machine's speed moves between invocations.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from scale import world

from swarmfield.engine.simulate import simulate
from swarmfield.io.yamlio import dump_yaml
from swarmfield.model.scenario import load_scenario
from swarmfield.results.result import Result, strict_json


def stages(path: Path, folder: Path) -> dict[str, float]:
    """Seconds of each stage of ``run --out`` on the scenario file ``path``, in this process,
    writing into ``folder``."""
    seconds = {}

    def timed(name, fn):
        t0 = time.perf_counter()
        value = fn()
        seconds[name] = time.perf_counter() - t0
        return value

    def write(name, text):
        timed(name, lambda: (folder / name).write_text(text(), encoding="utf-8"))

    sc = timed("read scenario", lambda: load_scenario(path))
    result = timed("simulate", lambda: simulate(sc))
    summary = timed("metrics", result.summary)
    arrays = {name: getattr(result, name) for name in Result.ARRAYS}
    timed("result.npz", lambda: np.savez(folder / "result.npz", **arrays))
    write("summary.json", lambda: strict_json(summary))
    write("scenario.yaml", lambda: dump_yaml(sc.model_dump(mode="json")))
    timed("(Result.write whole)", lambda: result.write(folder))
    return seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--steps", type=int, default=1000)
    args = parser.parse_args()
    if args.repeats < 1 or args.steps < 1:
        parser.error("--repeats and --steps must be at least 1")
    data = world(1000, 1000, args.steps)
    data["sim"]["record_every"] = 1
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "world.yaml"
        path.write_text(dump_yaml(data), encoding="utf-8")
        command = [sys.executable, "-m", "swarmfield", "run", str(path), "--force", "--quiet"]
        command += ["--out", str(Path(tmp) / "run")]
        totals = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            done = subprocess.run(command, capture_output=True, text=True)
            totals.append(time.perf_counter() - t0)
            if done.returncode not in (0, 1):  # 1: the goal was not reached, as expected
                sys.exit(f"{' '.join(command)} failed:\n{done.stderr}")
        first = simulate(load_scenario(path))  # loads the compiled engine, as the totals do
        runs = [stages(path, Path(tmp)) for _ in range(args.repeats)]
    print(f"run --out, 1,000 UAVs among 1,000 circles, {args.steps} steps, every one recorded")
    print(f"(the run: {first.status} after {first.steps} steps, {len(first.t)} frames):")
    print(f"  total (swarmfield run in a subprocess) {statistics.median(totals):8.3f} s")
    for name in runs[0]:
        print(f"  {name:<36} {statistics.median(r[name] for r in runs):8.3f} s")


if __name__ == "__main__":
    try:
        main()
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        raise SystemExit(130) from None
