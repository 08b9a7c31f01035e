"""The outcome of one simulation, and how it is written to and read from a run folder.

A run folder holds ``result.npz`` (arrays, read with ``allow_pickle=False``), ``summary.json``
(:func:`swarmfield.metrics.summary`) and ``scenario.yaml`` (the validated scenario that was run,
overrides applied). Files are written to temporary names and renamed, so a folder holds a
complete result or none.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path
from typing import IO, Any

import numpy as np
import yaml

from swarmfield.scenario import Scenario, scenario_from_dict


class Status(str, Enum):
    """Why a simulation stopped."""

    GOAL_REACHED = "goal_reached"
    TIMEOUT = "timeout"
    COLLISION = "collision"
    DIVERGED = "diverged"


@dataclass
class Result:
    """Recorded run. Time series are ``(T, n, d)`` (``T`` recorded frames), ``t`` is ``(T,)``.

    Attributes
    ----------
    scenario
        The scenario that was run.
    t, X, u, force, goals, in_zone
        Time, positions, velocities, the force the controller acted on, virtual targets, and
        influence-zone flags ``(T, n)``, at every ``sim.record_every``-th step and the last.
    status, message
        Why the run stopped, in a word and in a sentence.
    t_end, steps
        Time and number of Euler steps at the stop.
    path_length
        ``(n,)`` distance each UAV flew (summed over every step, not just recorded frames).
    min_obstacle_clearance
        Smallest signed distance of any UAV to any obstacle surface over every step.
    collisions
        How many times a UAV entered an obstacle.
    diverged_step
        Step at which the state went non-finite or blew up, else ``None``.
    events
        Planner events (escapes and the like).
    wall_time_s
        Seconds the simulation took.
    """

    scenario: Scenario
    t: np.ndarray
    X: np.ndarray
    u: np.ndarray
    force: np.ndarray
    goals: np.ndarray
    in_zone: np.ndarray
    status: Status
    message: str
    t_end: float
    steps: int
    path_length: np.ndarray
    min_obstacle_clearance: float
    collisions: int
    diverged_step: int | None = None
    events: list[dict[str, Any]] = field(default_factory=list)
    wall_time_s: float = 0.0
    _summary: dict[str, Any] | None = field(default=None, init=False, repr=False, compare=False)

    ARRAYS = ("t", "X", "u", "force", "goals", "in_zone", "path_length")

    @property
    def reached(self) -> bool:
        """Whether the goal was reached."""
        return self.status is Status.GOAL_REACHED

    def summary(self) -> dict[str, Any]:
        """The ``summary.json`` contents (see :func:`swarmfield.metrics.summary`), computed
        once per result (the shortest paths behind ``path_ratio`` are not free)."""
        from swarmfield.metrics import summary

        if self._summary is None:
            self._summary = summary(self)
        return self._summary

    def save(self, out_dir: str | Path) -> Path:
        """Write ``result.npz``, ``summary.json`` and ``scenario.yaml`` into ``out_dir``."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        arrays = {name: getattr(self, name) for name in self.ARRAYS}
        scenario = self.scenario.model_dump(mode="json")
        summary = self.summary()
        write_all(
            out,
            {
                "result.npz": lambda f: np.savez_compressed(f, **arrays),
                "scenario.yaml": lambda f: f.write(
                    yaml.safe_dump(scenario, sort_keys=False).encode()
                ),
                "summary.json": lambda f: f.write(json.dumps(summary, indent=2).encode()),
            },
        )
        return out

    @classmethod
    def load(cls, run_dir: str | Path) -> Result:
        """Read a run folder written by :meth:`save`."""
        run = Path(run_dir)
        summary = json.loads((run / "summary.json").read_text(encoding="utf-8"))
        scenario = scenario_from_dict(
            yaml.safe_load((run / "scenario.yaml").read_text(encoding="utf-8")),
            source=str(run / "scenario.yaml"),
        )
        with np.load(run / "result.npz", allow_pickle=False) as data:
            arrays = {name: data[name] for name in cls.ARRAYS}
        return cls(
            scenario=scenario,
            status=Status(summary["status"]),
            message=summary["message"],
            t_end=summary["t_end"],
            steps=summary["steps"],
            min_obstacle_clearance=summary["min_obstacle_clearance"],
            collisions=summary["collisions"],
            diverged_step=summary["diverged_step"],
            events=summary["events"],
            wall_time_s=summary["wall_time_s"],
            **arrays,
        )


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_all(out_dir: Path, writers: dict[str, Callable[[IO[bytes]], Any]]) -> None:
    """Write several files into ``out_dir`` all or none.

    Each writer fills a temporary binary file beside its target; only when every writer has
    succeeded are the files renamed into place.
    """
    staged: list[tuple[str, Path]] = []
    try:
        for name, write in writers.items():
            fd, tmp = tempfile.mkstemp(dir=out_dir, prefix=f".{name}.", suffix=".tmp")
            staged.append((tmp, out_dir / name))
            with os.fdopen(fd, "wb") as f:
                write(f)
            os.chmod(tmp, 0o666 & ~_umask())
        for tmp, final in staged:
            os.replace(tmp, final)
    finally:
        for tmp, _ in staged:
            Path(tmp).unlink(missing_ok=True)
