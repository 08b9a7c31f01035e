"""Engine benchmarks: ``python benchmarks/scale.py [--repeats N] [--quick] [--table]``.

Prints, all measured in this run on this machine:

1. compilation: the first run in a new process with an empty numba cache, and with the cache
   that run left (what every later process pays);
2. the paper's five-UAV step (4.1 Group 1, sat, at the paper's dt = 5e-4): microseconds per
   step in the numpy engine and the compiled one, and their ratio;
3. ``reproduce table2`` (18 runs) in process: numpy, compiled one by one, one compiled batch;
   then 2,000 seeded five-UAV variants of 4.1 Group 1 one by one and as one batch; then the
   trap benchmark's worlds (seed 0) with their escapes: ``dsa-aapf`` and ``sa-apf`` on 200
   worlds each as one compiled batch (the median, and the process's first batch, whose
   recordings may land in memory the process has not used yet), and numpy against compiled
   one by one on the first 10; then the ``moving`` family's worlds (seed 0, circles crossing
   the formation's way) under ``dsa-aapf``: numpy against compiled one by one on the first 5,
   and 40 as one compiled batch;
4. throughput in UAV-steps per second on seeded random worlds (``benchmarks/run.py``'s, built
   vectorized here), n UAVs among m circles, planner ``aapf``, for the compiled engine, the
   numpy engine (k-d tree culled) and ORCA (pyrvo), with each run's peak memory (RSS of a
   fresh process per cell, imports included). Each engine is timed per step over runs of 200
   steps (50 at n = 100,000; ORCA `ORCA_STEPS`), its set-up (scenario checks, building the
   planner: for ORCA, its RVO2 obstacles) apart and printed in its own columns (`cell` says
   how). ORCA flies the same worlds with the circles
   as the 32-gon RVO2 obstacles its planner builds (the field engines measure the circles
   exactly) and bodies of `ORCA_BODY` (less where starts lie closer), up to n x m = 1e6
   (``--table`` prints only items 4 and 5);
5. the safety filter's cost in the compiled step (``--safety`` prints only this): microseconds
   per step with ``planner.safety: {}`` against without, at n = 5 (a forest world with the
   family's bodies and limits) and at n = m = 1,000 (the throughput world, 200 steps), and
   their ratio.

Each figure is a median over ``--repeats`` runs; compare figures of one run of this script.
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

HERE = Path(__file__).resolve().parent
SCENARIOS = HERE.parent / "src" / "swarmfield" / "scenarios"
#: ORCA is measured up to this n x m, for two steps (its m 32-gon obstacles make a
#: step slow).
ORCA_LIMIT = 10**6
#: Steps of the compiled engine's short run; its time less those steps' is the set-up.
SHORT = 2
#: Steps ORCA's cells run (its steps are slow where it has many obstacles).
ORCA_STEPS = 12
#: Largest body radius of the UAVs ORCA flies (it refuses point bodies; the field engines fly
#: points): less where random starts lie closer.
ORCA_BODY = 0.05


def orca_body(start: np.ndarray) -> float:
    """The body radius for ORCA's UAVs: `ORCA_BODY`, or less so that no two starts overlap."""
    from scipy.spatial import cKDTree

    gap = cKDTree(start).query(start, k=2)[0][:, 1].min() if len(start) > 1 else np.inf
    return float(min(ORCA_BODY, 0.45 * gap))


def world(n: int, m: int, steps: int, seed: int = 0) -> dict:
    """n UAVs scattered over a square, m circles among them (none within 0.2 of a UAV), the
    goal far away; speeds capped at 5, so no run blows up (at 5 per second no UAV reaches a
    circle within 200 steps of 1e-4 s)."""
    rng = np.random.default_rng(seed)
    side = float(max(10.0, 2.0 * np.sqrt(n + m)))
    start = rng.uniform(0, side, size=(n, 2))
    start[0] = [side / 2, side / 2]
    tree = cKDTree(start)
    centres, radii = np.zeros((0, 2)), np.zeros(0)
    while len(centres) < m:
        c = rng.uniform(0, side, size=(2 * (m - len(centres)) + 8, 2))
        r = rng.uniform(0.1, 0.3, size=len(c))
        ok = tree.query(c)[0] > r + 0.2
        centres, radii = np.vstack([centres, c[ok]])[:m], np.concatenate([radii, r[ok]])[:m]
    return {
        "name": f"scale-n{n}-m{m}",
        "sim": {
            "dt": 1e-4,
            "t_max": steps * 1e-4,
            "collision": "record",
            "record_every": steps,
        },
        "uavs": {"start": start.tolist(), "gamma": 1.0, "v_max": 5.0},
        "formation": {
            "goal": [side * 20, side / 2],
            "offsets": (start[0] - start).tolist(),
            "edges": [[i, i + 1] for i in range(1, n)],
        },
        "obstacles": [
            {"circle": {"center": c, "radius": r}}
            for c, r in zip(centres.tolist(), radii.tolist(), strict=True)
        ],
        "planner": {"name": "aapf", "k_att0": 3, "k_rep": 3, "rho0": 3, "h": 1.7, "tau": 4},
    }


def cell(n: int, m: int, engine: str, steps: int, repeats: int) -> dict:
    """One throughput cell, in this process: UAV-steps/s per step, the set-up apart, and the
    peak RSS. ORCA and numpy run in the Python loop, which reports progress at every step
    here: the per-step time is the median of the times between reports (over ``repeats`` runs;
    one for ORCA, whose set-up is long), the set-up (scenario checks, the planner built: for
    ORCA its RVO2 obstacles, and the first step) the time to the first report. The compiled
    kernel would pause for each report, so there the per-step time is the difference of the
    medians of runs of ``steps`` and of `SHORT` steps over the steps between, the set-up the
    short run less its steps'."""
    from swarmfield.engine.simulate import simulate
    from swarmfield.model.scenario import scenario_from_dict

    def scenario(k: int):
        data = world(n, m, k)
        if engine == "orca":
            data["planner"] = {"name": "orca"}
            data["uavs"]["radius"] = orca_body(np.array(data["uavs"]["start"]))
        else:
            data["sim"]["engine"] = engine
        return scenario_from_dict(data)

    long = scenario(steps)
    if engine == "compiled":
        short = scenario(SHORT)
        simulate(short)  # the first run of a process loads the compiled code
        assert simulate(long).steps == steps
        t_long = median_time(lambda: simulate(long), repeats)
        t_short = median_time(lambda: simulate(short), repeats)
        per_step = max(t_long - t_short, 1e-12) / (steps - SHORT)
        setup = max(t_short - SHORT * per_step, 0.0)
    else:
        per, setups = [], []
        for _ in range(1 if engine == "orca" else repeats):  # ORCA's set-up is long
            stamps: list[float] = []
            t0 = time.perf_counter()
            ran = simulate(long, lambda _t, s=stamps: s.append(time.perf_counter())).steps
            assert ran == steps and len(stamps) == steps
            per.extend(np.diff(stamps))
            setups.append(stamps[0] - t0)
        per_step, setup = statistics.median(per), statistics.median(setups)
    return {"rate": n / per_step, "setup": setup, "peak_mib": peak_mib(), "steps": steps}


def peak_mib() -> float:
    """This process's peak resident memory: ``VmHWM`` of its address space (``ru_maxrss``
    survives ``exec`` on Linux, so a child started by a large parent would report the
    parent's)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    import resource  # not Linux: the nearest figure there is

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def in_subprocess(args: list[str], env: dict | None = None) -> dict:
    out = subprocess.run(
        [sys.executable, __file__, *args], capture_output=True, text=True, env=env, check=True
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def first_run() -> dict:
    """The first compiled run of a process: load, compile or read the cache, run."""
    from swarmfield.engine.simulate import simulate
    from swarmfield.model.scenario import load_scenario

    t0 = time.perf_counter()
    simulate(load_scenario(SCENARIOS / "paper-4.1-group1.yaml", ["sim.engine=compiled"]))
    return {"seconds": time.perf_counter() - t0}


def one_by_one(engine):
    """A stand-in for [`swarmfield.engine.simulate.simulate_batch`][] that runs each scenario alone
    in ``engine`` (what ``reproduce`` did before batches)."""

    def run(scenarios, on_result=None):
        results = []
        for i, sc in enumerate(scenarios):
            results.append(engine(sc))
            if on_result is not None:
                on_result(i, results[-1])
        return results

    return run


def variants(count: int) -> list:
    """``count`` seeded variants of 4.1 Group 1 at dt = 5e-4: gains, direction functions and
    the leader's start drawn at random, every one a run to the goal or to t_max."""
    from swarmfield.model.scenario import load_scenario, scenario_from_dict

    base = load_scenario(SCENARIOS / "paper-4.1-group1.yaml", ["sim.dt=5e-4"])
    data = base.model_dump(mode="json")
    rng = np.random.default_rng(0)
    out = []
    for _ in range(count):
        data["planner"]["k_att0"] = float(rng.uniform(2, 4))
        data["planner"]["k_rep"] = float(rng.uniform(2, 4))
        data["planner"]["controller"]["s"] = str(rng.choice(["sign", "sat", "smooth"]))
        data["uavs"]["start"][0] = [1.0, float(rng.uniform(9, 13))]
        out.append(scenario_from_dict(data))
    return out


def trap_data(planner: str, count: int) -> list[dict]:
    """The first ``count`` trap benchmark worlds of seed 0 under ``planner``."""
    from swarmfield.studies.traps import trap_world

    worlds = []
    for index in range(count):
        data = trap_world(0, index)[1]
        data["planner"]["name"] = planner
        worlds.append(data)
    return worlds


def traps(count: int, repeats: int) -> None:
    """The trap worlds with escapes: batches of ``count`` worlds per escape planner (the
    first batch of the process, whose recordings may land in memory it has not used yet, and
    the median of ``repeats``), and the numpy engine against the compiled one on the first ten
    worlds, run by run."""
    from swarmfield.engine.compiled import loop as compiled
    from swarmfield.model.scenario import scenario_from_dict

    print("\ntrap worlds of seed 0 with escapes (five UAVs, sim.t_max = 2 s):")
    for planner in ("dsa-aapf", "sa-apf"):
        worlds = [scenario_from_dict(data) for data in trap_data(planner, count)]
        t0 = time.perf_counter()
        results = compiled.simulate_batch(worlds)
        first = time.perf_counter() - t0
        uav_steps = 5 * sum(r.steps for r in results)
        escapes = sum(len(r.events) for r in results)
        del results
        wall = median_time(functools.partial(compiled.simulate_batch, worlds), repeats)
        spec_wall, fast_wall = one_by_one_walls(worlds[:10])
        print(f"  {planner}: {count} worlds as one batch on "
              f"{compiled.numba.get_num_threads()} threads {wall:.2f} s (median; the first "
              f"batch {first:.2f} s), {uav_steps:,} UAV-steps, {escapes} escapes: "
              f"{uav_steps / wall:.3g} UAV-steps/s (first {uav_steps / first:.3g});")  # fmt: skip
        print(f"    first 10 one by one: numpy {spec_wall:.2f} s, compiled {fast_wall:.3f} s "
              f"({spec_wall / fast_wall:.0f}x)")  # fmt: skip


def moving(count: int, repeats: int) -> None:
    """The ``moving`` family's worlds of seed 0 under ``dsa-aapf``: ``count`` as one compiled
    batch (median of ``repeats``), and numpy against compiled one by one on the first five."""
    from swarmfield.engine.compiled import loop as compiled
    from swarmfield.model.scenario import scenario_from_dict
    from swarmfield.studies.worlds import generate

    worlds = []
    for index in range(count):
        data = generate("moving", 0, index)
        data["planner"]["name"] = "dsa-aapf"
        worlds.append(scenario_from_dict(data))
    uav_steps = sum(r.scenario.n * r.steps for r in compiled.simulate_batch(worlds))
    wall = median_time(functools.partial(compiled.simulate_batch, worlds), repeats)
    spec_wall, fast_wall = one_by_one_walls(worlds[:5])
    print(
        f"\nmoving worlds of seed 0 (three circles crossing, dsa-aapf): {count} as one batch "
        f"{wall:.2f} s (median), {uav_steps:,} UAV-steps: {uav_steps / wall:.3g} UAV-steps/s;"
    )
    print(f"  first 5 one by one: numpy {spec_wall:.2f} s, compiled {fast_wall:.3f} s "
          f"({spec_wall / fast_wall:.0f}x)")  # fmt: skip


def safety_cost(repeats: int) -> None:
    """The compiled step with the safety filter against without, at n = 5 and n = m = 1,000."""
    from swarmfield.engine.simulate import simulate
    from swarmfield.model.scenario import scenario_from_dict
    from swarmfield.studies.worlds import generate

    def big(safety: str):
        data = world(1000, 1000, 200)
        data["planner"]["safety"] = {} if safety == "{}" else None
        return scenario_from_dict(data)

    def forest(safety: str):
        data = generate("forest", 0, 0)  # five UAVs in a V, bodies, 4 m/s, 8 m/s^2
        data["planner"]["safety"] = {} if safety == "{}" else None
        data["sim"]["collision"] = "record"
        return scenario_from_dict(data)

    print("\nthe safety filter in the compiled step (median us/step, filter on / off):")
    cases = {"n = 5 (forest world 0 of seed 0, to its stop)": forest,
             "n = m = 1,000 (200 steps)": big}  # fmt: skip
    for label, make in cases.items():
        per_step = {}
        for safety in ("{}", "null"):
            sc = make(safety)
            steps = simulate(sc).steps  # loads (or compiles) the kernel
            per_step[safety] = median_time(lambda sc=sc: simulate(sc), repeats) / steps
        on, off = per_step["{}"], per_step["null"]
        print(f"  {label}: {on * 1e6:.3g} / {off * 1e6:.3g} us/step, {on / off:.2f}x")


def one_by_one_walls(worlds: list) -> tuple[float, float]:
    """Seconds for the numpy engine and the compiled one to run ``worlds`` one by one (the
    same step counts asserted)."""
    from swarmfield.engine.compiled import loop as compiled
    from swarmfield.engine.loop import simulate_numpy

    t0 = time.perf_counter()
    fast = [compiled.simulate_compiled(sc) for sc in worlds]
    fast_wall = time.perf_counter() - t0
    t0 = time.perf_counter()
    spec = [simulate_numpy(sc) for sc in worlds]
    spec_wall = time.perf_counter() - t0
    assert [r.steps for r in fast] == [r.steps for r in spec]
    return spec_wall, fast_wall


def median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--quick", action="store_true", help="n and m up to 10,000")
    parser.add_argument("--cell", nargs=4, metavar=("N", "M", "ENGINE", "STEPS"))
    parser.add_argument("--safety", action="store_true", help="only the safety filter's cost")
    parser.add_argument("--table", action="store_true",
                        help="only the throughput table and the safety filter's cost")  # fmt: skip
    args = parser.parse_args()
    if args.repeats < 1:
        parser.error("--repeats must be at least 1")
    if args.cell:
        n, m, engine, steps = args.cell
        print(json.dumps(cell(int(n), int(m), engine, int(steps), args.repeats)))
        return
    if os.environ.get("SWARMFIELD_FIRST_RUN"):
        print(json.dumps(first_run()))
        return
    if args.safety:
        safety_cost(args.repeats)
        return
    if not args.table:
        engines(args)
    throughput(args)


def engines(args: argparse.Namespace) -> None:
    """Items 1-3 of the module docstring."""
    from swarmfield.engine.compiled import loop as compiled
    from swarmfield.engine.loop import simulate_numpy
    from swarmfield.engine.simulate import simulate, simulate_batch
    from swarmfield.model.scenario import load_scenario
    from swarmfield.studies import reproduce

    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache, "SWARMFIELD_FIRST_RUN": "1"}
        cold = in_subprocess([], env)["seconds"]
        warm = statistics.median(in_subprocess([], env)["seconds"] for _ in range(args.repeats))
    print(f"compiled engine, first run of a process: {cold:.2f} s compiling into an empty cache,")
    print(f"  {warm:.2f} s (median) once the cache holds it")

    sc = load_scenario(SCENARIOS / "paper-4.1-group1.yaml", ["sim.dt=5e-4"])
    steps = simulate(sc).steps
    fast = median_time(lambda: simulate(sc), args.repeats) / steps
    spec = median_time(lambda: simulate_numpy(sc), args.repeats) / steps
    print(f"\n4.1 Group 1 at dt = 5e-4 ({steps} steps of 5 UAVs):")
    print(f"  numpy {spec * 1e6:.1f} us/step, compiled {fast * 1e6:.2f} us/step:", end=" ")
    print(f"{spec / fast:.0f}x")

    def table2() -> None:
        reproduce.run_experiment("table2")

    batched = median_time(table2, args.repeats)
    reproduce.simulate_batch = one_by_one(compiled.simulate_compiled)
    fast = median_time(table2, args.repeats)
    reproduce.simulate_batch = one_by_one(simulate_numpy)
    spec = median_time(table2, args.repeats)
    reproduce.simulate_batch = simulate_batch
    print(f"\nreproduce table2 (18 runs and their summaries, in process): numpy {spec:.2f} s, "
          f"compiled one by one {fast:.2f} s, compiled batch {batched:.2f} s "
          f"({spec / batched:.0f}x numpy)")  # fmt: skip

    batch = variants(2000 if not args.quick else 400)
    uav_steps = sum(r.steps for r in compiled.simulate_batch(batch)) * 5
    alone = median_time(lambda: [compiled.simulate_compiled(sc) for sc in batch], args.repeats)
    together = median_time(lambda: compiled.simulate_batch(batch), args.repeats)
    print(f"\n{len(batch)} five-UAV scenarios (4.1 Group 1 variants, {uav_steps:,} UAV-steps):")
    print(f"  one by one {uav_steps / alone:.3g} UAV-steps/s, one batch on "
          f"{compiled.numba.get_num_threads()} threads {uav_steps / together:.3g} UAV-steps/s "
          f"({alone / together:.1f}x)")  # fmt: skip

    traps(200 if not args.quick else 40, args.repeats)
    moving(40 if not args.quick else 10, args.repeats)


def throughput(args: argparse.Namespace) -> None:
    """Items 4 and 5 of the module docstring."""
    print(f"\n{'n':>7} {'m':>7} {'compiled':>10} {'numpy':>10} {'orca':>10} "
          f"{'compiled/numpy':>15} {'compiled/orca':>14} {'set-up s c/n/o':>16} "
          f"{'peak MiB c/n/o':>15}")  # fmt: skip
    top = 10_000 if args.quick else 100_000
    # n = m = 100,000 is over the scenario cap of 1,000,000 values.
    sizes = [(n, m) for n in (100, 1000, 10_000, 100_000) for m in (10, 1000, 100_000)]
    sizes = [*sizes[:-1], (1000, 100), (1000, 10_000), (100_000, 10_000)]
    for n, m in sorted(set(sizes)):
        if n > top or m > top:
            continue
        steps = max(2 * SHORT, min(200, 5_000_000 // n))
        row = {}
        for engine in ("compiled", "numpy", "orca"):
            if engine == "orca" and n * m > ORCA_LIMIT:
                row[engine] = None
                continue
            k = ORCA_STEPS if engine == "orca" else steps
            row[engine] = in_subprocess(
                ["--cell", str(n), str(m), engine, str(k), "--repeats", str(args.repeats)]
            )
        rate = {e: "-" if v is None else f"{v['rate']:.3g}" for e, v in row.items()}
        c = row["compiled"]["rate"]
        ratio = {e: "-" if v is None else f"{c / v['rate']:.1f}x" for e, v in row.items()}
        setups = "/".join("-" if v is None else f"{v['setup']:.2g}" for v in row.values())
        peaks = "/".join("-" if v is None else f"{v['peak_mib']:.0f}" for v in row.values())
        print(f"{n:>7} {m:>7} {rate['compiled']:>10} {rate['numpy']:>10} {rate['orca']:>10} "
              f"{ratio['numpy']:>15} {ratio['orca']:>14} {setups:>16} {peaks:>15}")  # fmt: skip
    safety_cost(args.repeats)


if __name__ == "__main__":
    try:
        main()
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        raise SystemExit(130) from None
