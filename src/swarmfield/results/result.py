"""The outcome of one simulation, and how it is written to and read from a run folder.

A run folder holds ``result.npz`` (arrays, read with ``allow_pickle=False``), ``summary.json``
([`swarmfield.results.metrics.summary`][], strict JSON) and ``scenario.yaml`` (the validated
scenario that was run, overrides applied). The folder is built aside and moved into place whole
([`swarmfield.io.folders`][]); reading one checks every file against the others before any large
array is built.
"""

from __future__ import annotations

import json
import zipfile
import zlib
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from swarmfield.errors import RunFolderError, ScenarioError
from swarmfield.io.folders import staged
from swarmfield.io.yamlio import dump_yaml, read_yaml
from swarmfield.model.scenario import Scenario, scenario_from_dict


class Status(str, Enum):
    """Why a simulation stopped."""

    GOAL_REACHED = "goal_reached"
    TIMEOUT = "timeout"
    STALLED = "stalled"
    COLLISION = "collision"
    DIVERGED = "diverged"

    def __str__(self) -> str:
        """The value, as ``summary.json`` writes it (``goal_reached``)."""
        return self.value

    __format__ = str.__format__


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
        ``u`` is the velocity flown over the step from that frame: the vehicle's, or the
        step's displacement over ``dt`` where `sim.max_step` or the clearance guard shortened
        it (the last frame, with no step after it, keeps the vehicle's velocity).
    status, message
        Why the run stopped, in a word and in a sentence.
    t_end, steps
        Time and number of Euler steps at the stop.
    path_length
        ``(n,)`` distance each UAV flew (summed over every step, not just recorded frames).
    min_obstacle_clearance
        Smallest signed distance of any UAV to any obstacle surface over every step.
    collisions
        How many times a UAV's body entered an obstacle (or a step passed through one).
    uav_collisions
        How many times two UAV bodies began to overlap (``uavs.radius``).
    diverged_step
        Step at which the state went non-finite or blew up, else ``None``.
    events
        Planner events (escapes and the like).
    wall_time_s
        Seconds the simulation took.
    engine
        ``numpy`` or ``compiled``: the engine that ran it (``sim.engine``).
    folder
        The run folder it was read from ([`load`][]); ``None`` for a result not read from one.
    """

    scenario: Scenario
    t: np.ndarray
    X: np.ndarray
    u: np.ndarray
    force: np.ndarray
    goals: np.ndarray
    in_zone: np.ndarray
    status: str
    message: str
    t_end: float
    steps: int
    path_length: np.ndarray
    min_obstacle_clearance: float
    collisions: int
    uav_collisions: int = 0
    diverged_step: int | None = None
    events: list[dict[str, Any]] = field(default_factory=list)
    wall_time_s: float = 0.0
    engine: str = "numpy"
    folder: Path | None = field(default=None, repr=False, compare=False)
    _summary: dict[str, Any] | None = field(default=None, init=False, repr=False, compare=False)

    ARRAYS = ("t", "X", "u", "force", "goals", "in_zone", "path_length")

    @property
    def reached(self) -> bool:
        """Whether the goal was reached."""
        return self.status is Status.GOAL_REACHED

    def summary(self) -> dict[str, Any]:
        """The ``summary.json`` contents (see [`swarmfield.results.metrics.summary`][]), computed
        once per result (the shortest paths behind ``path_ratio`` are not free)."""
        from swarmfield.results.metrics import summary

        if self._summary is None:
            self._summary = summary(self)
        return self._summary

    def save(self, out_dir: str | Path, force: bool = False) -> Path:
        """Write the run folder ``out_dir`` all or nothing ([`swarmfield.io.folders.staged`][]);
        an earlier run there is replaced only with ``force``."""
        with staged(out_dir, force, {"kind": "run"}) as stage:
            self.write(stage)
        return Path(out_dir)

    def write(self, folder: Path) -> None:
        """Write ``result.npz``, ``summary.json`` and ``scenario.yaml`` into ``folder`` (a
        staging folder: see [`save`][]).

        ``result.npz`` is not compressed: deflate takes only about a tenth off the recorded
        floats, for some twenty times the time of writing them."""
        arrays = {name: getattr(self, name) for name in self.ARRAYS}
        np.savez(folder / "result.npz", **arrays)
        scenario = self.scenario.model_dump(mode="json")
        # An obstacle's fields all default to null (its one shape given, its motion if any):
        # the nulls left out, a 60,000-circle scenario stays within the size a folder is read.
        scenario["obstacles"] = [
            {key: value for key, value in o.items() if value is not None}
            for o in scenario["obstacles"]
        ]
        (folder / "scenario.yaml").write_text(dump_yaml(scenario), encoding="utf-8")
        (folder / "summary.json").write_text(strict_json(self.summary()), encoding="utf-8")

    @classmethod
    def load(cls, run_dir: str | Path) -> Result:
        """Read a run folder written by [`save`][], checking it first.

        Raises
        ------
        RunFolderError
            A file is missing, unreadable or damaged, or the arrays disagree with the summary
            (shapes, types, sizes); checked before any large array is read.
        """
        run = Path(run_dir)
        missing = [n for n in RUN_FILES if not (run / n).is_file()]
        if missing:
            raise RunFolderError(f"{run}: not a run folder (missing {', '.join(missing)})")
        summary = _read_summary(run / "summary.json")
        try:
            scenario = scenario_from_dict(
                read_yaml(run / "scenario.yaml"), source=str(run / "scenario.yaml")
            )
        except ScenarioError as err:
            raise RunFolderError(str(err)) from None
        arrays = _read_arrays(run / "result.npz", summary, scenario)
        return cls(
            scenario=scenario,
            status=Status(summary.status),
            message=summary.message,
            t_end=summary.t_end,
            steps=summary.steps,
            min_obstacle_clearance=(
                np.inf if summary.min_obstacle_clearance is None else summary.min_obstacle_clearance
            ),
            collisions=summary.collisions,
            uav_collisions=summary.uav_collisions,
            diverged_step=summary.diverged_step,
            events=summary.events,
            wall_time_s=summary.wall_time_s,
            engine=summary.engine,
            folder=run,
            **arrays,
        )


#: The files of a run folder.
RUN_FILES = ("summary.json", "result.npz", "scenario.yaml")
#: Largest summary.json read.
MAX_SUMMARY_BYTES = 50_000_000


def strict_json(data: Any) -> str:
    """JSON text with non-finite floats written as ``null`` (JSON has no Infinity or NaN)."""

    def clean(value: Any) -> Any:
        if isinstance(value, float):
            return value if np.isfinite(value) else None
        if isinstance(value, dict):
            return {k: clean(v) for k, v in value.items()}
        if isinstance(value, (list, tuple)):
            return [clean(v) for v in value]
        return value

    return json.dumps(clean(data), indent=2, allow_nan=False) + "\n"


class _SavedSummary(BaseModel):
    """The fields of ``summary.json`` that [`Result.load`][] reads back."""

    model_config = ConfigDict(strict=True, allow_inf_nan=False)

    status: str
    message: str
    t_end: Annotated[float, Field(ge=0)]
    steps: Annotated[int, Field(ge=0)]
    n_uavs: Annotated[int, Field(ge=1)]
    dim: Literal[2, 3]
    min_obstacle_clearance: float | None
    collisions: Annotated[int, Field(ge=0)]
    uav_collisions: Annotated[int, Field(ge=0)] = 0
    diverged_step: Annotated[int, Field(ge=0)] | None
    events: list[dict[str, Any]]
    wall_time_s: Annotated[float, Field(ge=0)]
    engine: Literal["numpy", "compiled"] = "numpy"

    @field_validator("status")
    @classmethod
    def _known_status(cls, value: str) -> str:
        known = [s.value for s in Status]
        if value not in known:
            raise ValueError(f"unknown status {value[:40]!r}, expected one of {known}")
        return value


def _read_summary(path: Path) -> _SavedSummary:
    def refuse(constant: str) -> None:
        raise ValueError(f"{constant} is not JSON")

    try:
        if path.stat().st_size > MAX_SUMMARY_BYTES:
            raise RunFolderError(f"{path}: larger than {MAX_SUMMARY_BYTES:,} bytes")
        data = json.loads(path.read_bytes().decode("utf-8"), parse_constant=refuse)
        return _SavedSummary.model_validate(data)
    except OSError as err:
        raise RunFolderError(f"{path}: cannot read ({err.strerror or err})") from None
    except ValidationError as err:
        first = err.errors()[0]
        where = ".".join(map(str, first["loc"])) or "summary"
        raise RunFolderError(f"{path}: {where}: {first['msg']}") from None
    except (ValueError, RecursionError) as err:  # bad UTF-8 or JSON
        raise RunFolderError(f"{path}: not a summary written by swarmfield ({err})") from None


def _read_arrays(path: Path, summary: _SavedSummary, scenario: Scenario) -> dict[str, np.ndarray]:
    """The arrays of ``result.npz``, each checked against the summary and the scenario
    (member present, dtype, shape, stored size) from its header before it is read."""
    n, d = scenario.n, scenario.dim
    if (summary.n_uavs, summary.dim) != (n, d):
        raise RunFolderError(
            f"{path.parent}: summary.json says {summary.n_uavs} UAVs in {summary.dim}D, "
            f"scenario.yaml {n} in {d}D"
        )
    max_steps = round(scenario.sim.t_max / scenario.sim.dt)
    if summary.steps > max_steps:
        raise RunFolderError(
            f"{path.parent}: summary.json says {summary.steps} steps; its scenario allows "
            f"{max_steps}"
        )
    most_frames = summary.steps // scenario.sim.record_every + 2
    try:
        with zipfile.ZipFile(path) as archive:
            headers = {name: _npy_header(archive, f"{name}.npy") for name in Result.ARRAYS}
            frames = headers["t"][0][0] if len(headers["t"][0]) == 1 else -1
            if not 1 <= frames <= most_frames:
                raise RunFolderError(
                    f"{path}: t has shape {headers['t'][0]}; the summary allows 1 to "
                    f"{most_frames} frames"
                )
            for name, (shape, dtype) in headers.items():
                want = _EXPECTED[name](frames, n, d)
                kind = "b" if name == "in_zone" else "f"
                if shape != want or dtype.kind != kind or dtype.itemsize > 8:
                    raise RunFolderError(
                        f"{path}: {name} is {dtype} {shape}, expected "
                        f"{'bool' if kind == 'b' else 'float64'} {want}"
                    )
        with np.load(path, allow_pickle=False) as data:
            return {name: data[name] for name in Result.ARRAYS}
    except RunFolderError:
        raise
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, zlib.error) as err:
        raise RunFolderError(f"{path}: damaged ({err})") from None


_EXPECTED = {
    "t": lambda T, n, d: (T,),
    "X": lambda T, n, d: (T, n, d),
    "u": lambda T, n, d: (T, n, d),
    "force": lambda T, n, d: (T, n, d),
    "goals": lambda T, n, d: (T, n, d),
    "in_zone": lambda T, n, d: (T, n),
    "path_length": lambda T, n, d: (n,),
}


def _npy_header(archive: zipfile.ZipFile, member: str) -> tuple[tuple[int, ...], np.dtype]:
    """Shape and dtype from an ``.npy`` member's header, refusing a member whose stored size
    does not match them."""
    try:
        info = archive.getinfo(member)
    except KeyError:
        raise RunFolderError(f"{archive.filename}: no array {member[:-4]!r}") from None
    with archive.open(info) as f:
        version = np.lib.format.read_magic(f)
        read = np.lib.format.read_array_header_1_0
        if version != (1, 0):
            read = np.lib.format.read_array_header_2_0
        shape, _, dtype = read(f)
        offset = f.tell()
    if dtype.hasobject:
        raise RunFolderError(f"{archive.filename}: {member[:-4]} holds Python objects")
    if info.file_size != offset + int(np.prod(shape, dtype=np.int64)) * dtype.itemsize:
        raise RunFolderError(f"{archive.filename}: {member[:-4]} is truncated or padded")
    return tuple(int(x) for x in shape), dtype
