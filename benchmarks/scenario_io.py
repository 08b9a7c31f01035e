"""Scenario files at scale: ``python benchmarks/scenario_io.py [--repeats N] [--only NAME]``.

Writes, in a temporary folder, five scenario files in the style of the shipped ones: 1,000
UAVs among 1,000 circles, 5 UAVs among 60,000 circles, 20,001 UAVs under the default ``sim``
(refused: 6,000 steps x 20,001 UAVs is over the UAV-step cap), 100,001 UAVs (refused: over the
UAV cap, their links after them in the file) and 5 UAVs beside one polygon of 5,000 vertices.
Prints for each the median over ``--repeats`` runs, wall clock and CPU, of parsing and
validating the file (``swarmfield.model.scenario.load_scenario``) and of writing it back as a
run folder does (``dump_yaml`` of the validated scenario, or of the data read where it is
refused), each task in a fresh process whose peak RSS beyond that of the imports is printed.
"""

from __future__ import annotations

import argparse
import json
import math
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: The benchmark files: UAVs, circles, polygon vertices and whether ``sim`` is short.
CASES = {
    "uavs-1000-circles-1000": (1000, 1000, 0, True),
    "circles-60000": (5, 60_000, 0, True),
    "uavs-20001": (20_001, 0, 0, False),
    "uavs-100001": (100_001, 0, 0, True),
    "polygon-5000": (5, 0, 5000, True),
}


def scenario_text(name: str) -> str:
    """The YAML text of a benchmark file, laid out as the shipped scenarios are."""
    n, circles, vertices, short = CASES[name]
    lines = [f"name: {name}"]
    if short:
        lines.append("sim: {dt: 0.01, t_max: 0.05}")
    lines += ["uavs:", "  start:"]
    lines += [f"  - [{i % 100}.5, {-5.0 - i // 100}]" for i in range(n)]
    lines += ["formation:", "  goal: [50, 10000]", "  edges:"]
    lines += [f"  - [{i}, {i + 1}]" for i in range(1, n)]
    lines.append("obstacles:" if circles or vertices else "obstacles: []")
    lines += [
        f"  - {{circle: {{center: [{3 * (i % 300)}.25, {10 + 3 * (i // 300)}.5], radius: 0.5}}}}"
        for i in range(circles)
    ]
    if vertices:
        lines += ["  - polygon:", "      vertices:"]
        for k in range(vertices):
            angle = 2 * math.pi * k / vertices
            lines.append(
                f"      - [{500 + 100 * math.cos(angle):.6f}, {500 + 100 * math.sin(angle):.6f}]"
            )
    return "\n".join(lines) + "\n"


def child(task: str, path: Path, repeats: int) -> dict:
    """In this process, ``repeats`` times: ``load`` the file (and leave what a run folder would
    write beside it as JSON: the validated scenario, or the data read where it is refused), or
    ``write`` that back as YAML; or nothing but the imports."""
    from swarmfield.errors import ScenarioError
    from swarmfield.io.yamlio import dump_yaml, read_yaml
    from swarmfield.model.scenario import load_scenario

    imports = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    kept, out = path.with_suffix(".json"), path.with_suffix(".out.yaml")
    found: dict = {"imports_mb": imports / 1024}
    walls, cpus = [], []
    for _ in range(repeats if task in ("load", "write") else 0):
        wall, cpu = time.perf_counter(), time.process_time()
        if task == "load":
            try:
                scenario, found["outcome"] = load_scenario(path), "valid"
            except ScenarioError as err:
                scenario, found["outcome"] = None, str(err).removeprefix(f"{path}: ")
        else:
            out.write_text(dump_yaml(json.loads(kept.read_text())), encoding="utf-8")
        walls.append(time.perf_counter() - wall)
        cpus.append(time.process_time() - cpu)
    if walls:
        found |= {"wall": statistics.median(walls), "cpu": statistics.median(cpus)}
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    if task == "load":
        data = read_yaml(path) if scenario is None else scenario.model_dump(mode="json")
        kept.write_text(json.dumps(data))
    if task == "write":
        found["written_mb"] = out.stat().st_size / 1e6
    return found | {"rss_mb": (peak - imports) / 1024}


def in_child(task: str, path: Path, repeats: int) -> dict:
    done = subprocess.run(
        [sys.executable, __file__, "--child", task, str(path), "--repeats", str(repeats)],
        capture_output=True, text=True, check=True,
    )  # fmt: skip
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--only", choices=list(CASES), action="append", help="only this file")
    parser.add_argument("--child", nargs=2, metavar=("TASK", "PATH"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(child(args.child[0], Path(args.child[1]), args.repeats)))
        return
    with tempfile.TemporaryDirectory() as folder:
        imports = in_child("imports", Path(folder), 0)["imports_mb"]
        print(f"peak RSS of the imports alone: {imports:.0f} MB; medians of {args.repeats} runs")
        for name in args.only or CASES:
            path = Path(folder) / f"{name}.yaml"
            path.write_text(scenario_text(name), encoding="utf-8")
            read, write = (
                in_child("load", path, args.repeats),
                in_child("write", path, args.repeats),
            )
            print(f"\n{name} ({path.stat().st_size / 1e6:.2f} MB): {read['outcome']}")
            for label, got in (("parse + validate", read), ("write back", write)):
                print(
                    f"  {label:17}{got['wall']:8.3f} s wall {got['cpu']:8.3f} s CPU, "
                    f"peak RSS +{got['rss_mb']:.0f} MB"
                    + (f", {got['written_mb']:.2f} MB written" if "written_mb" in got else "")
                )


if __name__ == "__main__":
    main()
