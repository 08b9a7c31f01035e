"""Seeded generator of U-shaped trap worlds, and the trap benchmark.

A trap is a U of interior ``depth`` by ``width`` with walls ``thickness`` thick, opening toward
one of the four axis directions, drawn as a row of overlapping circles, as three rectangles or
as one polygon. The leader's goal lies behind the closed side, so the straight way to it runs
into the U; the formation starts either inside the U or in front of its opening, heading in.
World ``k`` of seed ``S`` is the same on every machine.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from swarmfield.engine.simulate import simulate_batch
from swarmfield.errors import ScenarioError
from swarmfield.model.scenario import Scenario, apply_overrides, scenario_from_dict
from swarmfield.results.result import Result

CONSTRUCTIONS = ("circles", "rectangles", "polygon")
OPENINGS = {"left": 0.0, "down": 90.0, "right": 180.0, "up": 270.0}
V_OFFSETS = np.array([[0, 0], [1, -1], [1, 1], [2, -2], [2, 2]], dtype=float)
CENTER = np.array([10.0, 10.0])

#: The scenario settings shared by every trap: paper 4.3's parameters, the step cap and guard.
BASE: dict[str, Any] = {
    "sim": {"dt": 2e-4, "t_max": 2.0, "tol": 0.01, "max_step": 0.5, "min_clearance": 0.05},
    "planner": {
        "name": "dsa-aapf",
        "k_att0": 3,
        "k_rep": 3,
        "rho0": 3,
        "alpha": 0.2,
        "b": 0.9,
        "rho_g": 0.2,
        "h": [40, 4, 4, 4, 4],
        "tau": [27, 4, 4, 4, 4],
        "controller": {"s": "sat", "phi": "fixed-time"},
        "escape": {"t0": 10, "beta": 0.99, "c": 1.28, "theta0": 80},
    },
}


@dataclass(frozen=True)
class TrapSpec:
    """The drawn parameters of one trap world."""

    index: int
    construction: str
    opening: str
    depth: float
    width: float
    thickness: float
    start: str
    goal_distance: float


def _rotation(degrees: float) -> np.ndarray:
    a = np.radians(degrees)
    return np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])


def _walls(depth: float, width: float, t: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """The three walls as (low, high) corners in the U's frame (opening toward -x)."""
    h = width / 2
    return [
        (np.array([0.0, -h - t]), np.array([depth + t, -h])),
        (np.array([0.0, h]), np.array([depth + t, h + t])),
        (np.array([depth, -h]), np.array([depth + t, h])),
    ]


def _obstacles(spec: TrapSpec, to_world: Callable[[np.ndarray], np.ndarray]) -> list[dict]:
    d, w, t = spec.depth, spec.width, spec.thickness
    if spec.construction == "rectangles":
        out = []
        for lo, hi in _walls(d, w, t):
            corners = to_world(np.array([lo, hi]))
            out.append(
                {"box": {"min": corners.min(axis=0).tolist(), "max": corners.max(axis=0).tolist()}}
            )
        return out
    if spec.construction == "polygon":
        h = w / 2
        outline = np.array(
            [
                [0, -h - t],
                [d + t, -h - t],
                [d + t, h + t],
                [0, h + t],
                [0, h],
                [d, h],
                [d, -h],
                [0, -h],
            ],
            dtype=float,
        )
        return [{"polygon": {"vertices": to_world(outline).round(6).tolist()}}]
    r = t / 2  # circles along the wall centre lines, overlapping
    h = w / 2 + r
    lines = [((r, -h), (d + r, -h)), (((d + r), -h), (d + r, h)), ((d + r, h), (r, h))]
    centres = []
    for a, b in lines:
        a, b = np.array(a), np.array(b)
        count = int(np.ceil(np.linalg.norm(b - a) / (1.6 * r)))
        centres += [a + (b - a) * k / count for k in range(count + 1)]
    unique = np.unique(np.round(to_world(np.array(centres)), 6), axis=0)
    return [{"circle": {"center": c.tolist(), "radius": r}} for c in unique]


def trap_world(seed: int, index: int, n_uavs: int = 5) -> tuple[TrapSpec, dict[str, Any]]:
    """Trap world ``index`` of ``seed``: its parameters and a scenario (raw data).

    Draws are repeated until the scenario is valid (no UAV or slot inside a wall).
    """
    rng = np.random.default_rng([seed, index])
    while True:
        spec = TrapSpec(
            index=index,
            construction=str(rng.choice(CONSTRUCTIONS)),
            opening=str(rng.choice(list(OPENINGS))),
            depth=float(rng.uniform(3.0, 6.0)),
            width=float(rng.uniform(3.0, 7.0)),
            thickness=float(rng.uniform(0.3, 1.0)),
            start=str(rng.choice(["inside", "outside"])),
            goal_distance=float(rng.uniform(3.0, 8.0)),
        )
        rot = _rotation(OPENINGS[spec.opening])
        centre = np.array([(spec.depth + spec.thickness) / 2, 0.0])

        def to_world(p: np.ndarray, rot: np.ndarray = rot, centre: np.ndarray = centre):
            return (p - centre) @ rot.T + CENTER

        lateral = rng.uniform(-0.3, 0.3) * spec.width
        goal = np.array([spec.depth + spec.thickness + spec.goal_distance, lateral])
        if spec.start == "inside":
            leader = np.array(
                [rng.uniform(0.3, 0.7) * spec.depth, rng.uniform(-0.2, 0.2) * spec.width]
            )
        else:
            leader = np.array([-rng.uniform(2.0, 6.0), rng.uniform(-0.3, 0.3) * spec.width])
        heading = np.arctan2(*(goal - leader)[::-1])
        scale = min(1.0, spec.width / 6.0)
        offsets = (V_OFFSETS[:n_uavs] * scale) @ _rotation(np.degrees(heading)).T
        start = leader - offsets
        data = {
            "name": f"trap-{seed}-{index}",
            "description": f"generated trap: {asdict(spec)}",
            "uavs": {"start": to_world(start).tolist(), "gamma": [1, 3, 5, 3, 3][:n_uavs]},
            "formation": {
                "goal": to_world(goal[None])[0].tolist(),
                "offsets": (offsets @ rot.T).tolist(),
                "edges": [
                    e for e in ([1, 2], [1, 4], [1, 5], [2, 3], [3, 4], [4, 5]) if max(e) <= n_uavs
                ],
            },
            "obstacles": _obstacles(spec, to_world),
            "seed": index,
            **{k: dict(v) for k, v in BASE.items()},
        }
        data["planner"]["h"] = BASE["planner"]["h"][:n_uavs]
        data["planner"]["tau"] = BASE["planner"]["tau"][:n_uavs]
        try:
            scenario_from_dict(data)
        except ScenarioError:
            continue
        return spec, data


#: Runs per task of a worker process: a task's runs go through one [`simulate_batch`][].
BATCH_RUNS = 10

Prepared = tuple[dict[str, Any], Scenario | dict[str, Any]]


def _prepare_one(job: tuple[int, int, int, str, tuple[str, ...]]) -> Prepared:
    """One run's head (world spec, seed, planner) and its scenario; a world the overrides
    make invalid (a body radius larger than a start's clearance, say) gives the row of a
    refused run, not the end of a batch."""
    seed, index, n_uavs, planner, sets = job
    spec, data = trap_world(seed, index, n_uavs)
    head = {**asdict(spec), "seed": seed, "planner": planner}
    return head, validated(data, [*sets, f"planner.name={planner}"], spec_name(spec))


def validated(data: dict[str, Any], overrides: list[str], source: str) -> Scenario | dict[str, Any]:
    """The scenario of ``data`` with ``overrides``, or the row of a run they make invalid
    (status ``refused`` and the reason)."""
    try:
        given = apply_overrides(data, overrides) if overrides else data  # validation reads only
        return scenario_from_dict(given, source=source)
    except ScenarioError as err:
        return {"status": "refused", "reached": False, "refused": str(err)}


def batch_rows(prepared: list[Prepared]) -> list[dict[str, Any]]:
    """The rows of prepared runs, in order: each head, then the figures of
    [`result_row`][] (or the row of a refused run). The scenarios go through one
    [`simulate_batch`][]."""
    scenarios = [sc for _, sc in prepared if not isinstance(sc, dict)]
    results = iter(simulate_batch(scenarios))
    return [
        {**head, **(sc if isinstance(sc, dict) else result_row(next(results)))}
        for head, sc in prepared
    ]


def run_batches(
    prepare: Callable[[Any], Prepared], work: list[Any], jobs: int | None = None
) -> Iterator[dict[str, Any]]:
    """The rows of ``work`` in order, ``prepare`` making each job's run, in tasks of
    `BATCH_RUNS` runs over [`run_pool`][]'s workers (each task one batch)."""
    tasks = [work[k : k + BATCH_RUNS] for k in range(0, len(work), BATCH_RUNS)]
    for rows in run_pool(partial(_task_rows, prepare), tasks, jobs):
        yield from rows


def _task_rows(prepare: Callable[[Any], Prepared], task: list[Any]) -> list[dict[str, Any]]:
    """A worker's task; the workers are the parallelism, so its batch keeps to one thread."""
    from swarmfield.engine.compiled.loop import one_thread

    with one_thread():
        return batch_rows([prepare(job) for job in task])


def result_row(result: Result) -> dict[str, Any]:
    """A run's row of a benchmark table: every scalar summary figure and the path ratios."""
    s = result.summary()
    ratios = s["path_ratio"]
    return {
        "refused": None,
        **{key: s[key] for key in SUMMARY_FIGURES},
        "leader_path_length": s["path_length"][0],
        "path_ratio": ratios,
        "leader_path_ratio": None if ratios is None else ratios[0],
        "worst_path_ratio": None if ratios is None else max(ratios),
    }


def spec_name(spec: TrapSpec) -> str:
    """How a generated world is named in messages."""
    return f"trap world {spec.index}"


def check_overrides(sets: list[str], n_uavs: int = 5) -> None:
    """Validate ``--set`` overrides against world 0 of seed 0, so a typo fails before a batch
    starts; raises [`ScenarioError`][swarmfield.errors.ScenarioError]."""
    _, data = trap_world(0, 0, n_uavs)
    scenario_from_dict(apply_overrides(data, sets), source="--set")


def run_bench(
    planners: list[str],
    count: int,
    seed: int,
    n_uavs: int = 5,
    jobs: int | None = None,
    sets: list[str] | None = None,
) -> Iterator[dict[str, Any]]:
    """Run every planner on trap worlds ``0 .. count-1`` of ``seed``; yields one row per run.

    ``sets`` are ``key.path=value`` overrides applied to every world (e.g. ``sim.dt=1e-4``);
    runs go through [`run_batches`][].
    """
    extra = tuple(sets or ())
    work = [(seed, i, n_uavs, p, extra) for i in range(count) for p in planners]
    yield from run_batches(_prepare_one, work, jobs)


def run_pool(
    func: Callable[[Any], Any], work: list[Any], jobs: int | None = None, ordered: bool = True
) -> Iterator[Any]:
    """``func`` over ``work`` in ``jobs`` worker processes (default: one per core), in order
    (or as they finish, with ``ordered`` false).

    Workers ignore Ctrl-C; the caller's ``KeyboardInterrupt`` (or closing the generator)
    terminates them at once, so a batch stops within a second.
    """
    workers = jobs or os.cpu_count() or 1
    if workers == 1:
        yield from map(func, work)
        return
    with multiprocessing.Pool(workers, initializer=_ignore_interrupts) as pool:  # exit: terminate
        yield from (pool.imap if ordered else pool.imap_unordered)(func, work)


def _ignore_interrupts() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def bench_table(rows: list[dict[str, Any]], by: tuple[str, ...] = ("planner",)) -> list[dict]:
    """Per value of the columns ``by`` (in order of appearance): success rate (of the worlds not
    refused), collisions, and over the runs that reached the goal the median and 90th
    percentile of ``t_end``, the leader's path length and ``path_ratio``, and the median of the
    worst UAV's ``path_ratio``."""
    out = []
    for key in dict.fromkeys(tuple(r[c] for c in by) for r in rows):
        every = [r for r in rows if tuple(r[c] for c in by) == key]
        mine = [r for r in every if r["status"] != "refused"]
        ok = [r for r in mine if r["reached"]]
        t = np.array([r["t_end"] for r in ok])
        length = np.array([r["leader_path_length"] for r in ok])
        ratio = np.array([r["leader_path_ratio"] for r in ok])
        worst = np.array([r["worst_path_ratio"] for r in ok])

        def q(a: np.ndarray, p: float) -> float | None:
            return float(np.percentile(a, p)) if a.size else None

        out.append(
            {
                **dict(zip(by, key, strict=True)),
                "runs": len(mine),
                "refused": len(every) - len(mine),
                "reached": len(ok),
                "success_rate": len(ok) / len(mine) if mine else 0.0,
                "collisions": sum(r["collisions"] for r in mine),
                "uav_collisions": sum(r["uav_collisions"] for r in mine),
                "t_end_median": q(t, 50),
                "t_end_p90": q(t, 90),
                "path_median": q(length, 50),
                "path_p90": q(length, 90),
                "ratio_median": q(ratio, 50),
                "ratio_p90": q(ratio, 90),
                "worst_ratio_median": q(worst, 50),
            }
        )
    return out


#: The figures of [`swarmfield.results.metrics.summary`][] a row carries as they are, and their
#: column types.
SUMMARY_FIGURES = {
    "status": "string",
    "reached": "bool",
    "message": "string",
    "t_end": "double",
    "steps": "int64",
    "dt": "double",
    "controller": "string",
    "n_uavs": "int64",
    "dim": "int64",
    "max_final_deviation": "double",
    "min_obstacle_clearance": "double",
    "min_uav_distance": "double",
    "collisions": "int64",
    "uav_collisions": "int64",
    "min_uav_gap": "double",
    "reformation_time": "double",
    "formation_error_rms": "double",
    "formation_error_max": "double",
    "connectivity": "double",
    "escapes": "int64",
    "escape_failures": "int64",
    "diverged_step": "int64",
    "wall_time_s": "double",
    "engine": "string",
}
#: The column types of a row of [`batch_rows`][]: fixed, so every flush of a table has the same
#: schema whatever row comes first (a refused world's row has nulls for every figure).
FIGURE_TYPES = {
    "refused": "string",
    **SUMMARY_FIGURES,
    "leader_path_length": "double",
    "path_ratio": "list",
    "leader_path_ratio": "double",
    "worst_path_ratio": "double",
}


def arrow_type(kind: str) -> Any:
    """The pyarrow type of a `FIGURE_TYPES` entry."""
    import pyarrow as pa

    return pa.list_(pa.float64()) if kind == "list" else pa.type_for_alias(kind)


class RunsWriter:
    """``runs.parquet`` written as the rows come: a row group every ``every`` rows, so an
    interrupted batch keeps every finished run.

    Use as a context manager; [`add`][] one row per run.
    """

    def __init__(self, path: Path, every: int = 20) -> None:
        self.path, self.every = path, every
        self.rows: list[dict[str, Any]] = []
        self.written = 0
        self._writer: Any = None

    def __enter__(self) -> RunsWriter:
        return self

    def add(self, row: dict[str, Any]) -> None:
        """Queue one row; flush when ``every`` are waiting."""
        self.rows.append(row)
        if len(self.rows) >= self.every:
            self.flush()

    def flush(self) -> None:
        """Write the waiting rows as one row group."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        if not self.rows:
            return
        if self._writer is None:
            kinds = {name: arrow_type(kind) for name, kind in FIGURE_TYPES.items()}
            schema = pa.schema(
                [
                    pa.field(name, kinds.get(name) or pa.array([value]).type)
                    for name, value in self.rows[0].items()
                ]
                + [pa.field(name, kind) for name, kind in kinds.items() if name not in self.rows[0]]
            )
            self._writer = pq.ParquetWriter(self.path, schema)
        self._writer.write_table(pa.Table.from_pylist(self.rows, schema=self._writer.schema))
        self.written += len(self.rows)
        self.rows = []

    def __exit__(self, *exc: object) -> None:
        self.flush()
        if self._writer is not None:
            self._writer.close()
