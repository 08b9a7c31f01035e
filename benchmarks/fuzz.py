"""Fuzz the command line: ``python benchmarks/fuzz.py [--files N] [--sets N] [--jobs J]``.

Mutates the shipped scenarios into ``--files`` damaged scenario files (numbers scaled by
factors from -1 to 1e6, values replaced by hostile ones, keys dropped, misspelt or repeated,
polygons closed or flattened, starts moved into obstacles, bytes flipped, text truncated,
non-UTF-8 bytes, nesting and alias bombs, huge integers) and ``--sets`` hostile ``--set``
overrides of intact scenarios, then runs ``swarmfield validate`` and ``swarmfield run --out``
on every case, each in a fresh forked process with a time limit (``--timeout``) and an
address-space limit (``--memory``).

The shipped scenarios are first cut to ``sim.t_max = 0.02`` s so that ten thousand runs take
minutes, not days; the mutations then change ``sim.t_max`` and ``sim.dt`` like every other
value, so long and endless runs are still asked for.

Prints the counts: clean rejections (exit 2 and one line starting ``error:``), files accepted
by ``validate``, runs by outcome (exit 0 / 1), internal errors (exit 3), other failures (a
traceback, another exit code, a multi-line error), hangs (over the time limit), runs over 2 GB
of peak RSS, and the slowest case and the largest peak RSS. Target: 0 internal errors, 0 other
failures, 0 hangs, 0 over 2 GB. The seed (``--seed``) makes the corpus reproducible.
"""

from __future__ import annotations

import argparse
import collections
import contextlib
import copy
import io
import json
import multiprocessing
import os
import random
import resource
import shutil
import signal
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import yaml

from swarmfield.cli import app
from swarmfield.io.yamlio import read_yaml
from swarmfield.studies.reproduce import scenario_path

SHIPPED = sorted(p.name for p in scenario_path("paper-4.1-group1.yaml").parent.glob("*.yaml"))
CUT = {"t_max": 0.02}
GB = 1 << 30

HOSTILE: list[Any] = [
    None, True, False, 0, -1, 1, 2, 3, 10**6, 2**63, -(2**63), 0.0, -0.0, 1e-12, 5e-324,
    1e300, -1e300, float("inf"), float("-inf"), float("nan"), 0.5, 1e-3, 1e-6, 100.0,
    "", "x", "1.5", "1:30", "1e-4", "yes", "null", "é", "\u202e", "x" * 5000, [], {}, [[]],
    [0, 0], [0, 0, 0], [0, 0, 0, 0], [1e300, 1e300], [float("nan"), 0], [[0, 0]] * 3,
    {"a": 1}, [1, 2], [[1, 2]], [[1, 1], [1, 2]], [True, False],
]  # fmt: skip
SCALES = [-1, 0, 1e-3, 0.1, 0.5, 2, 10, 1e3, 1e6]
TEXT_ATTACKS = [
    lambda t, r: t[: r.randrange(len(t))],
    lambda t, r: t.replace(":", "", 1),
    lambda t, r: t + "\nsim: {dt: 1.0e-3}\n",
    lambda t, r: t + "\nseed: " + "9" * r.choice([20, 40, 5000]) + "\n",
    lambda t, r: "a: " + "[" * r.choice([40, 1000]) + "]" * 1000 + "\n" + t,
    lambda t, r: "\ufeff" + t,
    lambda t, r: t.replace("\n", "\r\n"),
    lambda t, r: t.replace("  ", "\t", 1),
    lambda t, r: t + "\nx: !!python/object/apply:os.system [ls]\n",
    lambda t, r: t + "\nx: !!binary aGVsbG8=\n",
    lambda t, r: "\n".join(
        ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
        + [f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 10)}]" for i in range(1, 9)]
    ),
]
BYTE_ATTACKS = [
    lambda b, r: b[: r.randrange(1, len(b))] + bytes([r.randrange(128, 256)]) + b[-20:],
    lambda b, r: bytes(x ^ (1 << r.randrange(8)) if r.random() < 0.01 else x for x in b),
    lambda b, r: b.decode().encode("utf-16"),
    lambda b, r: b"\x1f\x8b\x08\x00" + bytes(r.randrange(256) for _ in range(200)),
    lambda b, r: b.replace(b"\n", b"\x00", 1),
]


def _leaves(node: Any, path: tuple = ()) -> list[tuple]:
    out = [path] if path else []
    if isinstance(node, dict):
        for key, value in node.items():
            out += _leaves(value, (*path, key))
    elif isinstance(node, list):
        for i, value in enumerate(node):
            out += _leaves(value, (*path, i))
    return out


def _parent(data: Any, path: tuple) -> Any:
    for part in path[:-1]:
        data = data[part]
    return data


def _mutate_data(data: dict, r: random.Random) -> dict:
    data = copy.deepcopy(data)
    for _ in range(r.choice([1, 1, 2, 3])):
        leaves = _leaves(data)
        path = r.choice(leaves)
        parent, key = _parent(data, path), path[-1]
        kind = r.random()
        value = parent[key]
        if kind < 0.3 and isinstance(value, (int, float)) and not isinstance(value, bool):
            parent[key] = value * r.choice(SCALES)  # plausible type, odd size
        elif kind < 0.6:
            parent[key] = copy.deepcopy(r.choice(HOSTILE))
        elif kind < 0.7 and isinstance(parent, dict):
            del parent[key]
        elif kind < 0.8 and isinstance(parent, dict):
            parent[str(key)[:-1] + r.choice("xyz_")] = parent.pop(key)
        elif kind < 0.9 and isinstance(parent, list) and parent:
            parent.append(copy.deepcopy(parent[0]))  # e.g. a polygon closed as a ring
        else:
            obstacles = data.get("obstacles")
            if isinstance(obstacles, list) and obstacles and isinstance(data.get("uavs"), dict):
                shape = obstacles[0]
                centre = None
                if isinstance(shape, dict):
                    inner = next(iter(shape.values()), None)
                    if isinstance(inner, dict):
                        centre = inner.get("center") or inner.get("min")
                        if centre is None and isinstance(inner.get("vertices"), list):
                            centre = inner["vertices"][0]
                starts = data["uavs"].get("start")
                if isinstance(starts, list) and starts and centre is not None:
                    starts[0] = copy.deepcopy(centre)  # a start inside an obstacle
    return data


def build_cases(files: int, sets: int, seed: int, folder: Path) -> list[list[str]]:
    """Write the mutated files into ``folder``; return every command line to run."""
    r = random.Random(seed)
    bases = {}
    for name in SHIPPED:
        data = read_yaml(scenario_path(name))
        data["sim"] = {**data.get("sim", {}), **CUT}
        bases[name] = data
        (folder / f"base-{name}").write_text(yaml.safe_dump(data, sort_keys=False))
    cases: list[list[str]] = []
    for i in range(files):
        name = r.choice(SHIPPED)
        path = folder / f"case-{i:05d}.yaml"
        kind = r.random()
        if kind < 0.7:
            text = yaml.safe_dump(_mutate_data(bases[name], r), sort_keys=False)
            path.write_text(text, encoding="utf-8")
        elif kind < 0.85:
            text = yaml.safe_dump(bases[name], sort_keys=False)
            path.write_text(r.choice(TEXT_ATTACKS)(text, r), encoding="utf-8", errors="replace")
        else:
            raw = yaml.safe_dump(bases[name], sort_keys=False).encode()
            path.write_bytes(r.choice(BYTE_ATTACKS)(raw, r))
        cases.append([str(path)])
    for _ in range(sets):
        name = r.choice(SHIPPED)
        base = bases[name]
        overrides = []
        for _ in range(r.choice([1, 1, 2])):
            paths = [*_leaves(base), ("sim", "nope"), ("uavs", "start", "²"), ("a",) * 40]
            key = ".".join(str(p) for p in r.choice(paths))
            value = r.choice(HOSTILE)
            text = json.dumps(value) if not isinstance(value, str) else value
            if isinstance(value, float) and value != value:
                text = ".nan"
            overrides += ["--set", f"{key}={text}"]
        cases.append([str(folder / f"base-{name}"), *overrides])
    return cases


def _limit(memory: int) -> None:
    resource.setrlimit(resource.RLIMIT_AS, (memory, memory))


def _invoke(args: list[str]) -> tuple[int, str]:
    """One command in this process: its exit code and what it printed on stderr."""
    err = io.StringIO()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        try:
            app(args, prog_name="swarmfield")
            code = 0
        except SystemExit as exit_:
            code = int(exit_.code or 0)
        except BaseException as exc:  # anything escaping the command line is a finding
            return -1, f"{type(exc).__name__}: {exc}"
    return code, err.getvalue()


def _child(args: list[str], memory: int, conn: Any) -> None:
    _limit(memory)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    t0 = time.perf_counter()
    code, err = _invoke(args)
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    conn.send((code, err, time.perf_counter() - t0, rss))


def run_case(job: tuple[list[str], str, int, float]) -> tuple[str, str, float, int, str]:
    """Run one command in a forked process; classify what happened."""
    args, command, memory, timeout = job
    out = tempfile.mkdtemp(prefix="fuzz-run-")
    full = [command, *args] + (["--out", f"{out}/r", "-q"] if command == "run" else [])
    parent, child = multiprocessing.Pipe(duplex=False)
    proc = multiprocessing.get_context("fork").Process(target=_child, args=(full, memory, child))
    proc.start()
    child.close()
    ready = parent.poll(timeout)
    if not ready:
        proc.kill()
        proc.join()
        shutil.rmtree(out, ignore_errors=True)
        return command, "hang", timeout, 0, " ".join(args)
    try:
        code, err, seconds, rss = parent.recv()
    except EOFError:  # the child died (e.g. killed by the memory limit)
        code, err, seconds, rss = -9, "child died", 0.0, 0
    proc.join()
    shutil.rmtree(out, ignore_errors=True)
    lines = err.strip().splitlines()
    if code == 2 and len(lines) == 1 and lines[0].startswith("error: "):
        verdict = "rejected"
    elif code == 0 and not lines and command == "validate":
        verdict = "accepted"
    elif code in (0, 1) and not lines:
        verdict = "ran: goal reached" if code == 0 else "ran: goal not reached"
    elif code == 3:
        verdict = "internal error"
    else:
        verdict = "other failure"
    return command, verdict, seconds, rss, f"{' '.join(args)} -> {code}: {err.strip()[:300]}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--files", type=int, default=10_000)
    parser.add_argument("--sets", type=int, default=2_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--timeout", type=float, default=120.0, help="seconds per command")
    parser.add_argument("--memory", type=float, default=4.0, help="GB of address space")
    parser.add_argument("--show", type=int, default=5, help="findings printed per kind")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="swarmfield-fuzz-") as tmp:
        folder = Path(tmp)
        cases = build_cases(args.files, args.sets, args.seed, folder)
        jobs = [
            (case, command, int(args.memory * GB), args.timeout)
            for case in cases
            for command in ("validate", "run")
        ]
        counts: collections.Counter = collections.Counter()
        findings: dict[str, list[str]] = collections.defaultdict(list)
        slowest, biggest = (0.0, ""), 0
        t0 = time.perf_counter()
        with multiprocessing.pool.ThreadPool(args.jobs) as pool:
            for k, (command, verdict, seconds, rss, what) in enumerate(
                pool.imap_unordered(run_case, jobs, chunksize=4), 1
            ):
                counts[(command, verdict)] += 1
                counts[("over 2 GB", "")] += rss > 2 * GB
                if verdict in ("internal error", "other failure", "hang"):
                    findings[verdict].append(f"{command} {what}")
                slowest = max(slowest, (seconds, f"{command} {what[:120]}"))
                biggest = max(biggest, rss)
                if k % 1000 == 0:
                    print(f"  {k} / {len(jobs)} commands, {time.perf_counter() - t0:.0f} s",
                          file=sys.stderr, flush=True)  # fmt: skip
    seconds = time.perf_counter() - t0
    print(f"{len(cases)} cases ({args.files} files, {args.sets} --set cases), seed {args.seed}, "
          f"{len(jobs)} commands in {seconds:.0f} s on {args.jobs} workers")  # fmt: skip
    for command in ("validate", "run"):
        ran = ("accepted",) if command == "validate" else ("ran: goal reached",
                                                             "ran: goal not reached")  # fmt: skip
        for verdict in ("rejected", *ran, "internal error", "other failure", "hang"):
            print(f"  {command:8s} {verdict:22s} {counts[(command, verdict)]:6d}")
    print(f"  peak RSS over 2 GB: {counts[('over 2 GB', '')]}; largest {biggest / 2**20:.0f} MB")
    print(f"  slowest command: {slowest[0]:.1f} s ({slowest[1]})")
    for verdict, items in findings.items():
        print(f"{verdict}: {len(items)}")
        for item in items[: args.show]:
            print(f"    {item}")


if __name__ == "__main__":
    import multiprocessing.pool

    try:
        main()
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        raise SystemExit(130) from None
