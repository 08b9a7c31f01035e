"""Sweep benchmarks: ``python benchmarks/sweep.py [--runs N] [--jobs J] [--repeats R]``.

Prints, all measured in this run on this machine:

1. a sweep of ``--runs`` (default 10,000) variants of the paper's 4.1 Group 1 world (random
   ``k_att0``, ``k_rep`` and ``alpha``, the compiled engine), through ``swarmfield sweep``'s
   own function: wall time and runs per second with the local process pool and with a Dask
   ``LocalCluster`` of as many worker processes, both new for each sweep (start-up included)
   and warm (one cluster, started and given a small sweep first, as a user's running cluster
   is), and their ratios to the pool; ``--repeats`` sweeps of each, interleaved, medians;
2. resuming after a kill: the same sweep started as a ``swarmfield sweep`` command, killed
   with SIGKILL part-way (the command and its workers), then resumed (``run_sweep(...,
   resume=True)``, what ``--resume`` calls): how many rows the folder kept, how many runs the
   resume ran, and whether the table ends with every run once.
"""

from __future__ import annotations

import argparse
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml


def spec(runs: int) -> dict:
    """``runs`` variants of 4.1 Group 1 (the sweep benchmarked)."""
    return {
        "name": "bench-4.1",
        "world": {"scenario": "paper-4.1-group1.yaml"},
        "random": {
            "samples": runs,
            "seed": 0,
            "ranges": {
                "planner.k_att0": {"low": 5, "high": 20},
                "planner.k_rep": {"low": 2, "high": 8},
                "planner.alpha": {"low": 0.1, "high": 0.4},
            },
        },
        "batch": 100,
    }


def timed_sweep(
    path: Path, out: Path, executor: str, jobs: int, scheduler: str | None = None
) -> float:
    from swarmfield.studies.sweep import load_sweep, run_sweep

    start = time.perf_counter()
    run_sweep(
        load_sweep(path), out, executor=executor, jobs=jobs, scheduler=scheduler, force=True
    )
    return time.perf_counter() - start


def rows(out: Path) -> list[int]:
    from swarmfield.studies.sweep import read_runs

    return read_runs(out).column("run").to_pylist()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=int, default=10_000)
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--repeats", type=int, default=1)
    args = parser.parse_args()
    if args.runs < 1:
        parser.error("--runs must be at least 1")
    if args.jobs < 1:
        parser.error("--jobs must be at least 1")
    if args.repeats < 1:
        parser.error("--repeats must be at least 1")
    with tempfile.TemporaryDirectory(prefix="swarmfield-sweep-bench-") as work:
        measure(args, Path(work))  # the sweeps' folders go with it, even on Ctrl-C


def measure(args: argparse.Namespace, work: Path) -> None:
    """Both parts of the benchmark, with the sweeps' folders under ``work``."""
    path = work / "bench.yaml"
    path.write_text(yaml.safe_dump(spec(args.runs)), encoding="utf-8")
    from swarmfield.studies.sweep import _dask_client, expand, load_sweep, run_batch, run_sweep

    sweep = load_sweep(path)
    run_batch(sweep, [next(expand(sweep))])  # compile (or load) the engine outside the timing

    print(f"1. {args.runs:,} runs of 4.1 Group 1 variants, {args.jobs} workers")
    times: dict[str, list[float]] = {"local": [], "dask": [], "warm": []}
    with _dask_client(args.jobs, None) as client:  # the warm cluster, started once
        address = client.scheduler.address
        warm_up = work / "warm-up.yaml"
        warm_up.write_text(yaml.safe_dump(spec(20 * args.jobs)), encoding="utf-8")
        timed_sweep(warm_up, work / "warm-up", "dask", args.jobs, address)  # load the kernels
        for _ in range(args.repeats):  # interleaved, so a drift of the machine's speed hits all
            for executor, seconds in times.items():
                kind, scheduler = ("dask", address) if executor == "warm" else (executor, None)
                seconds.append(timed_sweep(path, work / executor, kind, args.jobs, scheduler))
                assert rows(work / executor) == list(range(args.runs))
    labels = {"local": "process pool", "dask": "dask, new cluster", "warm": "dask, warm cluster"}
    for executor, seconds in times.items():
        median = statistics.median(seconds)
        print(
            f"   {labels[executor]:18s}: {median:6.1f} s  {args.runs / median:6.0f} runs/s  "
            f"(median of {args.repeats}: {', '.join(f'{t:.1f}' for t in seconds)} s)"
        )
    for executor in ("dask", "warm"):
        ratios = [d / c for d, c in zip(times[executor], times["local"], strict=True)]
        listed = ", ".join(f"{r:.2f}" for r in ratios)
        print(f"   {labels[executor]} / process pool, pair by pair: median "
              f"{statistics.median(ratios):.2f} ({listed})")  # fmt: skip

    print("2. kill and resume (swarmfield sweep, SIGKILL part-way)")
    out = work / "killed"
    cmd = [sys.executable, "-m", "swarmfield", "sweep", str(path), "--out", str(out), "-q"]
    proc = subprocess.Popen([*cmd, "-j", str(args.jobs)], start_new_session=True)
    time.sleep(max(3.0, 0.4 * statistics.median(times["local"])))
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    kept = rows(out)
    started = time.perf_counter()
    resumed = run_sweep(sweep, out, resume=True, jobs=args.jobs)
    final = rows(out)
    print(
        f"   killed with {len(kept):,} of {args.runs:,} rows kept ({len(set(kept)):,} distinct); "
        f"the resume ran {resumed.done - resumed.skipped:,} runs (missing: "
        f"{args.runs - len(kept):,}) in {time.perf_counter() - started:.1f} s"
    )
    print(
        f"   final table: {len(final):,} rows, {len(set(final)):,} distinct, "
        f"every run once: {final == list(range(args.runs))}"
    )


if __name__ == "__main__":
    try:
        main()
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        raise SystemExit(130) from None
