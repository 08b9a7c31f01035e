"""Rows of many runs: each run's figures as one table row, runs in batches over worker
processes, and the tables of rows (the trap benchmark, `compare` and sweeps all write these).

A row is a run's head (what it is: world, seed, planner, swept values) and the figures of
[`result_row`][]: every scalar of the summary named in `SUMMARY_FIGURES`, with the Arrow type
`FIGURE_TYPES` gives it, so every table has one schema whatever row comes first.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from swarmfield.engine.simulate import simulate_batch
from swarmfield.errors import ScenarioError
from swarmfield.io.workers import run_pool
from swarmfield.model.scenario import Scenario, apply_overrides, scenario_from_dict
from swarmfield.results.result import Result

#: Runs per task of a worker process: a task's runs go through one [`simulate_batch`][].
BATCH_RUNS = 10

Prepared = tuple[dict[str, Any], Scenario | dict[str, Any]]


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
    `BATCH_RUNS` runs over [`swarmfield.io.workers.run_pool`][]'s workers (each task one batch)."""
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


def bench_table(rows: list[dict[str, Any]], by: tuple[str, ...] = ("planner",)) -> list[dict]:
    """Per value of the columns ``by`` (in order of appearance): success rate (of the worlds not
    refused), collisions, and over the runs that reached the goal the median and 90th
    percentile of ``t_end``, the leader's path length and ``path_ratio``, and the median of the
    worst UAV's ``path_ratio`` (each over the runs that have the figure: a path ratio may be
    null where no shortest path was estimated)."""
    out = []
    for key in dict.fromkeys(tuple(r[c] for c in by) for r in rows):
        every = [r for r in rows if tuple(r[c] for c in by) == key]
        mine = [r for r in every if r["status"] != "refused"]
        ok = [r for r in mine if r["reached"]]
        t, length, ratio, worst = (
            np.array([r[c] for r in ok if r[c] is not None], dtype=float)
            for c in ("t_end", "leader_path_length", "leader_path_ratio", "worst_path_ratio")
        )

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
