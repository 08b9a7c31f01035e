"""Studies: many runs over a grid and/or random ranges of scenario keys, planners, seeds and
worlds, written as they finish and resumable (``swarmfield sweep``).

A sweep file (YAML) names its worlds (one or more scenario files, or a world family of
[`swarmfield.studies.worlds`][]), a ``grid`` of values and ``random`` ranges over any scenario key
path (``planner.k_att0``) or family parameter (``family.density``), the planners and the
scenario seeds. [`expand`][] turns it into runs numbered ``0 .. N-1`` in a fixed order;
run ``i`` is the same on every machine and executor.

Runs go out in batches of ``batch``; each finished batch becomes one Parquet file
``DIR/runs.parquet/part-<first run>.parquet`` (written under a hidden name, then renamed, so
a part is whole or absent). ``--resume`` reads which runs the parts hold and runs only the
others, so an interrupted sweep never loses or doubles a row. ``DIR/sweep.yaml`` is the sweep
as run, and the folder's marker records a fingerprint of the sweep and its scenario files: a
different sweep cannot resume into the folder.

Executors: ``local`` (worker processes on this machine) and ``dask`` (a
``dask.distributed`` cluster: a ``LocalCluster`` or a running scheduler; extra
``swarmfield[dask]``). Both run the same batches, so their rows are equal.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import itertools
import json
import logging
import math
import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import Field, ValidationError, model_validator

from swarmfield.errors import OutputError, ScenarioError, SweepError, missing_extra
from swarmfield.io.folders import MARKER, check_target, staged, write_file
from swarmfield.io.yamlio import dump_yaml, read_yaml
from swarmfield.model.scenario import parse_assignments, set_values
from swarmfield.model.sections import Section, validation_message
from swarmfield.studies.rows import FIGURE_TYPES, arrow_type, batch_rows, validated
from swarmfield.studies.worlds import FAMILIES, family_params, generate

#: The table of a sweep folder: a folder of Parquet parts, read whole by
#: ``pyarrow.parquet.read_table``.
RUNS = "runs.parquet"
#: Most runs one sweep may expand to (the run list is held in memory, about 1 kB a run).
MAX_RUNS = 1_000_000
#: The columns that say which run a row is, before its parameters.
RUN_COLUMNS = {
    "run": "int64",
    "world": "string",
    "world_index": "int64",
    "planner": "string",
    "seed": "int64",
}

Scalar = bool | int | float | str
Seed = Annotated[int, Field(ge=0, lt=2**63)]


class WorldSpec(Section):
    """``world``: ``scenario`` (one file or a list; paths relative to the sweep file, or the
    names of shipped scenarios) or ``family`` with ``worlds`` worlds of ``seed`` and
    ``params``."""

    scenario: str | list[str] | None = None
    family: str | None = None
    worlds: Annotated[int, Field(ge=1, le=1_000_000)] = 1
    seed: Seed = 0
    params: dict[str, Any] = Field(default_factory=dict)

    @model_validator(mode="after")
    def _one_kind(self) -> WorldSpec:
        if (self.scenario is None) == (self.family is None):
            raise ValueError("give exactly one of scenario or family")
        if self.family is not None and self.family not in FAMILIES:
            raise ValueError(f"family: unknown {self.family!r}, expected one of {list(FAMILIES)}")
        if self.scenario is not None and (self.params or "worlds" in self.model_fields_set):
            raise ValueError("worlds and params belong to a family, not to scenario files")
        return self


class RangeSpec(Section):
    """One random range: uniform in ``[low, high]``, or log-uniform with ``log``; rounded to
    whole numbers with ``integer``."""

    low: float
    high: float
    log: bool = False
    integer: bool = False

    @model_validator(mode="after")
    def _ordered(self) -> RangeSpec:
        if not self.low <= self.high:
            raise ValueError(f"low ({self.low:g}) is above high ({self.high:g})")
        if self.log and self.low <= 0:
            raise ValueError("a log range needs low > 0")
        return self


class RandomSpec(Section):
    """``random``: ``samples`` points drawn with ``seed`` from the ``ranges``."""

    samples: Annotated[int, Field(ge=1, le=MAX_RUNS)]
    seed: Seed = 0
    ranges: Annotated[dict[str, RangeSpec], Field(min_length=1)]


class SweepSpec(Section):
    """A sweep file (see the module docstring)."""

    name: str = "sweep"
    description: str = ""
    world: WorldSpec
    planners: Annotated[list[str], Field(min_length=1)] | None = None
    grid: dict[str, Annotated[list[Scalar | list[float]], Field(min_length=1)]] = Field(
        default_factory=dict
    )
    random: RandomSpec | None = None
    seeds: (
        Annotated[int, Field(ge=1, le=MAX_RUNS)] | Annotated[list[Seed], Field(min_length=1)] | None
    ) = None
    set: list[str] = Field(default_factory=list)
    batch: Annotated[int, Field(ge=1, le=100_000)] = 20

    @model_validator(mode="after")
    def _keys(self) -> SweepSpec:
        from swarmfield.method.planners import PLANNERS

        for name in self.planners or []:
            if name not in PLANNERS:
                raise ValueError(f"planners: unknown {name!r}, expected names of {list(PLANNERS)}")
        keys = list(self.grid) + list(self.random.ranges if self.random else [])
        for key in keys:
            if keys.count(key) > 1:
                raise ValueError(f"{key}: in both grid and random")
            if key in ("planner.name", "seed"):
                raise ValueError(f"{key}: give it as {'seeds' if key == 'seed' else 'planners'}")
            if key in RUN_COLUMNS or key in FIGURE_TYPES:
                raise ValueError(f"{key}: a column of every row, not a parameter")
            if key.startswith("family.") and self.world.family is None:
                raise ValueError(f"{key}: family parameters need world.family")
        for key, values in self.grid.items():
            kinds = {"number" if type(v) in (int, float) else type(v).__name__ for v in values}
            if len(kinds) > 1:
                raise ValueError(f"grid.{key}: values of mixed kinds {sorted(kinds)}")
        return self


@dataclass(frozen=True)
class Sweep:
    """A validated sweep: the spec, and the name, path and raw data of each scenario file
    (none for a family), read once so that workers elsewhere need no files."""

    spec: SweepSpec
    worlds: tuple[tuple[str, str, dict[str, Any]], ...]
    fixed: tuple[tuple[str, Any], ...]  # the spec's ``set``, parsed

    @property
    def parameters(self) -> list[str]:
        """The swept keys, grid first, in file order."""
        random = list(self.spec.random.ranges) if self.spec.random else []
        return [*self.spec.grid, *random]

    def fingerprint(self) -> str:
        """Hash of the spec and of the scenario files' contents: equal for the same sweep."""
        h = hashlib.sha256(json.dumps(self.spec.model_dump(mode="json"), sort_keys=True).encode())
        for _, _, data in self.worlds:
            h.update(json.dumps(data, sort_keys=True).encode())
        return h.hexdigest()


def shipped_sweeps() -> dict[str, Path]:
    """The sweep files shipped with swarmfield (``sweeps/NAME.yaml``), by name."""
    folder = resources.files("swarmfield") / "sweeps"
    return {Path(str(p)).stem: Path(str(p)) for p in folder.iterdir() if p.name.endswith(".yaml")}


def _scenario_file(name: str, root: Path) -> Path:
    from swarmfield.studies.reproduce import scenario_path

    for path in (root / name, scenario_path(name), scenario_path(f"{name}.yaml")):
        if path.is_file():
            return path
    raise SweepError(
        f"world.scenario: {name}: no such file (relative to {root}) or shipped scenario"
    )


def load_sweep(path: str | Path) -> Sweep:
    """Read and check a sweep file, or a shipped sweep by name ([`shipped_sweeps`][]).

    Every run's scenario is checked by [`check`][] before anything runs, so a typo in a key
    path or a value out of range fails at once, naming the key.
    """
    path = Path(path)
    if not path.is_file() and path.suffix == "" and str(path) in shipped_sweeps():
        path = shipped_sweeps()[str(path)]
    if not path.is_file():
        known = ", ".join(sorted(shipped_sweeps()))
        raise SweepError(f"{path}: no such sweep file (shipped sweeps: {known})")
    data = read_yaml(path)
    if not isinstance(data, dict):
        raise SweepError(f"{path}: expected a mapping (world, grid, random, planners, seeds)")
    try:
        spec = SweepSpec.model_validate(data)
    except ValidationError as err:
        raise SweepError(f"{path}: {validation_message(err, root='sweep')}") from None
    root = path.absolute().parent
    names = spec.world.scenario
    files = [] if names is None else [names] if isinstance(names, str) else names
    worlds = []
    for name in files:
        try:
            file = _scenario_file(name, root)
        except SweepError as err:
            raise SweepError(f"{path}: {err}") from None
        data = read_yaml(file)
        if not isinstance(data, dict):
            raise SweepError(f"{file}: expected a mapping of sections")
        worlds.append((file.stem, str(file), data))
    if len({w[0] for w in worlds}) < len(worlds):
        raise SweepError(f"{path}: world.scenario: two files of the same name")
    try:
        fixed = parse_assignments(spec.set, "set:")
    except ScenarioError as err:
        raise SweepError(f"{path}: {err}") from None
    sweep = Sweep(spec, tuple(worlds), tuple(fixed))
    try:
        check(sweep)
    except (ScenarioError, SweepError) as err:
        raise SweepError(f"{path}: {err}") from None
    return sweep


def _random_points(spec: RandomSpec | None) -> list[dict[str, Any]]:
    if spec is None:
        return [{}]
    rng = np.random.default_rng(spec.seed)
    columns = {}
    for key, r in spec.ranges.items():
        lo, hi = (math.log(r.low), math.log(r.high)) if r.log else (r.low, r.high)
        u = rng.uniform(lo, hi, spec.samples)
        values = np.exp(u) if r.log else u
        columns[key] = [round(float(v)) for v in values] if r.integer else values.tolist()
    return [{k: v[i] for k, v in columns.items()} for i in range(spec.samples)]


def count_runs(sweep: Sweep) -> int:
    """How many runs the sweep expands to."""
    s = sweep.spec
    worlds = len(sweep.worlds) or s.world.worlds
    grid = math.prod(len(v) for v in s.grid.values())
    samples = s.random.samples if s.random else 1
    seeds = 1 if s.seeds is None else s.seeds if isinstance(s.seeds, int) else len(s.seeds)
    return worlds * grid * samples * len(s.planners or [None]) * seeds


def expand(sweep: Sweep) -> Iterator[dict[str, Any]]:
    """Every run of the sweep, numbered from 0: world, then grid point and random sample,
    then planner, then seed (so the runs of one world come together)."""
    s = sweep.spec
    total = count_runs(sweep)
    if total > MAX_RUNS:
        raise SweepError(f"the sweep expands to {total:,} runs, over the limit of {MAX_RUNS:,}")
    worlds = (
        [(name, 0) for name, _, _ in sweep.worlds]
        if sweep.worlds
        else [(s.world.family, i) for i in range(s.world.worlds)]
    )
    grid = [dict(zip(s.grid, v, strict=True)) for v in itertools.product(*s.grid.values())]
    points = [{**g, **r} for g in grid for r in _random_points(s.random)]
    seeds = [None] if s.seeds is None else range(s.seeds) if isinstance(s.seeds, int) else s.seeds
    number = itertools.count()
    for (world, index), point, planner, seed in itertools.product(
        worlds, points, s.planners or [None], seeds
    ):
        yield {
            "run": next(number),
            "world": world,
            "world_index": index,
            "planner": planner,
            "seed": seed,
            **point,
        }


def _world_data(sweep: Sweep, run: dict[str, Any]) -> tuple[dict[str, Any], str]:
    """The raw scenario of a run's world, before its overrides, and its name in messages."""
    s = sweep.spec
    for name, path, data in sweep.worlds:
        if name == run["world"]:
            return data, path
    params = {**s.world.params}
    params.update({k[7:]: v for k, v in run.items() if k.startswith("family.")})
    family = str(s.world.family)
    key = json.dumps(params, sort_keys=True)
    return _generated(family, s.world.seed, run["world_index"], key), f"{family} world"


@functools.lru_cache(maxsize=64)
def _generated(family: str, seed: int, index: int, params: str) -> dict[str, Any]:
    """[`swarmfield.studies.worlds.generate`][], once per world in a process (the runs of one world
    come together); callers copy before changing it ([`set_values`][] does)."""
    return generate(family, seed, index, json.loads(params))


def run_data(sweep: Sweep, run: dict[str, Any]) -> tuple[dict[str, Any], str]:
    """A run's raw scenario (its world with the sweep's ``set``, its parameters, planner and
    seed) and its world's name in messages."""
    data, source = _world_data(sweep, run)
    values = [*sweep.fixed]
    values += [(k, run[k]) for k in sweep.parameters if not k.startswith("family.")]
    if run["planner"] is not None:
        values.append(("planner.name", run["planner"]))
    if run["seed"] is not None:
        values.append(("seed", run["seed"]))
    return set_values(data, values), source


def _prepared(sweep: Sweep, run: dict[str, Any]) -> tuple[dict[str, Any], Any]:
    """A run's identity and parameters (planner and seed filled in where the scenario chose
    them), and its validated scenario or the row of its refusal."""
    try:
        data, source = run_data(sweep, run)
    except ScenarioError as err:  # family parameters that leave no room, say
        return run, {"status": "refused", "reached": False, "refused": str(err)}
    if run["planner"] is None or run["seed"] is None:  # the scenario's own, as a column
        from swarmfield.model.scenario import Scenario
        from swarmfield.model.sections import PlannerSpec

        planner = data.get("planner", {})
        name = planner.get("name") if isinstance(planner, dict) else None
        seed = data.get("seed", Scenario.model_fields["seed"].default)
        seed = seed if type(seed) is int else None  # an invalid one: the row is refused
        run = {
            **run,
            "planner": run["planner"] or str(name or PlannerSpec().name),
            "seed": run["seed"] if run["seed"] is not None else seed,
        }
    return run, validated(data, [], source)


def run_batch(sweep: Sweep, runs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The rows of a batch of runs, in order (the unit of work shipped to a worker): each
    run's identity and parameters, then every figure of [`swarmfield.studies.rows.result_row`][]
    (``refused`` with the reason where the parameters make the scenario invalid; without
    ``planners`` the planner is the scenario's own), by
    [`swarmfield.studies.rows.batch_rows`][]."""
    return batch_rows([_prepared(sweep, run) for run in runs])


def check(sweep: Sweep) -> None:
    """Validate every distinct world and the first and last value of every parameter, before
    any run: a misspelt key path or a value out of range is one [`SweepError`][].

    Family parameters are validated by their model; scenario keys by building the scenario.
    """
    from swarmfield.model.scenario import scenario_from_dict

    s = sweep.spec
    if s.world.family is not None:
        family_params(s.world.family, s.world.params)
    first = next(iter(expand(sweep)))
    probes = []
    for key in sweep.parameters:
        if key in s.grid:
            where, ends = f"grid.{key}", [s.grid[key][0], s.grid[key][-1]]
        else:
            r = s.random.ranges[key]  # type: ignore[union-attr]
            where = f"random.ranges.{key}"
            ends = [round(r.low), round(r.high)] if r.integer else [r.low, r.high]
        probes += [(f"{where} = {json.dumps(v)}", {**first, key: v}) for v in ends]
    probes += [(f"world {name}", {**first, "world": name}) for name, _, _ in sweep.worlds]
    probes.append(("the first run", first))
    for where, run in probes:
        try:
            family = {k[7:]: v for k, v in run.items() if k.startswith("family.")}
            if family:
                family_params(str(s.world.family), {**s.world.params, **family})
            scenario_from_dict(*run_data(sweep, run))
        except ScenarioError as err:
            raise SweepError(f"{where}: {err}") from None


def schema(sweep: Sweep) -> Any:
    """The Parquet schema of every part: run columns, parameters, figures."""
    import pyarrow as pa

    fields = [pa.field(k, pa.type_for_alias(v)) for k, v in RUN_COLUMNS.items()]
    for key in sweep.parameters:
        if key in sweep.spec.grid:
            kind = pa.array(sweep.spec.grid[key]).type
            if pa.types.is_integer(kind):
                kind = pa.int64()
        else:
            integer = sweep.spec.random.ranges[key].integer  # type: ignore[union-attr]
            kind = pa.int64() if integer else pa.float64()
        fields.append(pa.field(key, kind))
    fields += [pa.field(k, arrow_type(v)) for k, v in FIGURE_TYPES.items()]
    return pa.schema(fields)


def _parts(out: Path) -> list[Path]:
    return sorted((out / RUNS).glob("part-*.parquet"))


def _read(path: Path, columns: list[str] | None = None) -> Any:
    """A part (or the folder of parts) as a table; a damaged one is a one-line error."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        return pq.read_table(path, columns=columns)
    except (OSError, pa.ArrowException) as err:
        text = " ".join(str(err).split())[:120]
        raise SweepError(f"{path}: cannot be read ({text}); remove it and --resume") from None


def done_runs(out: Path) -> set[int]:
    """The run numbers the folder's parts hold."""
    done: set[int] = set()
    for part in _parts(out):
        done.update(_read(part, ["run"]).column("run").to_pylist())
    return done


def read_runs(out: str | Path) -> Any:
    """The rows of a sweep folder as a ``pyarrow.Table``, in run order."""
    out = Path(out)
    marker = _marker(out)
    if marker.get("kind") != "sweep":
        raise SweepError(f"{out}: not a sweep folder (no sweep marker)")
    parts = _parts(out)
    if not parts:
        raise SweepError(f"{out}: holds no finished runs yet")
    for part in parts:  # name the damaged part, if one is
        _read(part, ["run"])
    return _read(out / RUNS).sort_by("run")


def _marker(out: Path) -> dict[str, Any]:
    try:
        return json.loads((out / MARKER).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}


def _write_marker(out: Path, marker: dict[str, Any]) -> None:
    write_file(out / MARKER, json.dumps(marker, sort_keys=True).encode())


def _write_part(out: Path, rows: list[dict[str, Any]], kind: Any) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    part = out / RUNS / f"part-{rows[0]['run']:09d}.parquet"
    tmp = part.with_name(f".{part.name}.{os.getpid()}.tmp")
    try:
        pq.write_table(pa.Table.from_pylist(rows, schema=kind), tmp)
        os.replace(tmp, part)
    except OSError as err:
        raise OutputError(f"{part}: cannot write ({err.strerror or err})") from None
    finally:
        tmp.unlink(missing_ok=True)


@dataclass
class Progress:
    """What a sweep has done so far, passed to the ``progress`` callback."""

    total: int
    done: int
    skipped: int  # already in the folder when the sweep (re)started


def prepare(sweep: Sweep, out: Path, resume: bool, force: bool) -> list[dict[str, Any]]:
    """Create the sweep folder, or check the one to resume; returns the runs still to do."""
    marker = _marker(out)
    ours = marker.get("kind") == "sweep"
    total = count_runs(sweep)
    if resume:
        if not ours:
            raise OutputError(f"{out}: not a sweep folder to resume; run without --resume")
        if marker.get("fingerprint") != sweep.fingerprint():
            raise SweepError(
                f"{out}: was started by a different sweep (its file or scenario files changed); "
                "give a new --out, or --force to replace it"
            )
        for stale in (out / RUNS).glob(".part-*.tmp"):
            stale.unlink(missing_ok=True)
        done = done_runs(out)
        return [r for r in expand(sweep) if r["run"] not in done]
    if ours and not force and any(out.iterdir()):
        raise OutputError(
            f"{out}: holds a sweep ({len(done_runs(out))} of {marker.get('total', '?')} runs); "
            "add --resume to finish it or --force to replace it"
        )
    check_target(out, force)
    marker = {
        "kind": "sweep",
        "name": sweep.spec.name,
        "fingerprint": sweep.fingerprint(),
        "total": total,
        "complete": False,
    }
    with staged(out, force, marker) as stage:
        (stage / RUNS).mkdir()
        data = sweep.spec.model_dump(mode="json", exclude_defaults=True)
        if sweep.worlds:
            data["world"]["scenario"] = [path for _, path, _ in sweep.worlds]
        (stage / "sweep.yaml").write_text(dump_yaml(data), encoding="utf-8")
    return list(expand(sweep))


def batches(runs: list[dict[str, Any]], size: int) -> list[list[dict[str, Any]]]:
    """Consecutive runs in batches of ``size``."""
    return [runs[i : i + size] for i in range(0, len(runs), size)]


Executor = Literal["local", "dask"]


def run_sweep(
    sweep: Sweep,
    out: str | Path,
    *,
    resume: bool = False,
    force: bool = False,
    executor: Executor = "local",
    jobs: int | None = None,
    scheduler: str | None = None,
    progress: Callable[[Progress], None] | None = None,
) -> Progress:
    """Run a sweep into the folder ``out`` (see the module docstring).

    Parameters
    ----------
    resume
        Finish the sweep already in ``out``: only its missing runs are run.
    force
        Replace an earlier result in ``out``.
    executor
        ``local``: ``jobs`` worker processes (default: one per core; 1 runs in this process).
        ``dask``: a ``dask.distributed`` ``LocalCluster`` of ``jobs`` worker processes, or the
        cluster whose scheduler is at ``scheduler`` (``tcp://HOST:PORT``).
    progress
        Called once before the first batch (``done`` counts the runs kept from before) and
        after every finished batch.

    Returns
    -------
    Progress
        The final counts. A ``KeyboardInterrupt`` stops the workers; every finished batch is
        in the folder, and ``resume`` finishes the rest.
    """
    out = Path(out)
    with contextlib.ExitStack() as stack:
        client = None
        if executor == "dask" or scheduler is not None:  # before the folder: a bad address
            client = stack.enter_context(_dask_client(jobs, scheduler))  # leaves none
        todo = prepare(sweep, out, resume, force)
        total = count_runs(sweep)
        state = Progress(total=total, done=total - len(todo), skipped=total - len(todo))
        kind = schema(sweep)
        workers = 1 if scheduler is not None else jobs or os.cpu_count() or 1
        # batches small enough that every worker has several (the rows do not depend on it)
        size = max(1, min(sweep.spec.batch, math.ceil(len(todo) / (4 * workers))))
        work = batches(todo, size)
        if client is not None:
            results = _dask_results(client, sweep, work)
        else:
            results = _local_results(sweep, work, jobs)
        if progress is not None:
            progress(state)
        with contextlib.closing(results):  # stops the workers on Ctrl-C
            for rows in results:
                _write_part(out, rows, kind)
                state.done += len(rows)
                if progress is not None:
                    progress(state)
    marker = _marker(out)
    marker.update(complete=True)
    _write_marker(out, marker)
    return state


def _one_thread_batch(sweep: Sweep, runs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """A worker's batch where the workers are the parallelism (a process pool's or a Dask
    cluster's): its compiled batch keeps to one thread, so there are no more threads than
    cores."""
    from swarmfield.engine.compiled.loop import one_thread

    with one_thread():
        return run_batch(sweep, runs)


def _batch_job(job: tuple[Sweep, list[dict[str, Any]]]) -> list[dict[str, Any]]:
    """A process pool's batch ([`_one_thread_batch`][])."""
    return _one_thread_batch(*job)


def _local_results(
    sweep: Sweep, work: list[list[dict[str, Any]]], jobs: int | None
) -> Iterator[list[dict[str, Any]]]:
    from swarmfield.io.workers import run_pool

    yield from run_pool(_batch_job, [(sweep, b) for b in work], jobs, ordered=False)


@contextlib.contextmanager
def _dask_client(jobs: int | None, scheduler: str | None) -> Iterator[Any]:
    """A client of the cluster whose scheduler is at ``scheduler``, or of a new
    ``LocalCluster`` of ``jobs`` worker processes; both closed on the way out."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise missing_extra("--executor dask needs dask.distributed", "dask") from None
    cluster = None
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout="10s")
        except (OSError, TimeoutError, ValueError) as err:
            text = " ".join(str(err).split())[:160]
            raise OutputError(f"--scheduler {scheduler}: cannot connect ({text})") from None
    else:
        import dask

        # Measured to cost runs their time: the workers' statistical profiler (a sample every
        # 10 ms) and the nanny's MALLOC_TRIM_THRESHOLD_ (glibc then returns freed memory at
        # once, and every run's arrays are fresh pages: 16 % slower than the process pool).
        # Its workers' warnings (tasks cancelled by Ctrl-C, say) are not the user's business.
        quiet = {
            "distributed.worker.profile.enabled": False,
            "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
            "distributed.nanny.pre-spawn-environ.DASK_LOGGING__DISTRIBUTED": "error",
        }
        logging.getLogger("distributed").setLevel(logging.ERROR)
        with dask.config.set(quiet):
            cluster = LocalCluster(
                n_workers=jobs or os.cpu_count() or 1,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                # its scheduler's HTTP server (health, metrics) on a free local port: on
                # 8787 it warns, and moves, beside a cluster the user already has there
                scheduler_kwargs={"dashboard_address": "127.0.0.1:0", "dashboard": False},
            )
        client = Client(cluster)
    try:
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _same(sweep: Sweep) -> Sweep:
    """``sweep`` itself, as a task's result the cluster can compute again."""
    return sweep


def _dask_results(
    client: Any, sweep: Sweep, work: list[list[dict[str, Any]]]
) -> Iterator[list[dict[str, Any]]]:
    """The batches' rows as they finish on the cluster; each batch on one thread of compiled
    code, as the cluster's threads and processes are the parallelism."""
    from distributed import as_completed

    if not work:
        return
    # A task's result, not scattered data: the active memory manager keeps one copy of what
    # no task waits for, and a scattered value lost with its worker is gone for good, while a
    # result is computed again (with the batches whose rows were lost with it).
    shared = client.submit(_same, sweep, pure=False)
    futures = [client.submit(_one_thread_batch, shared, b, pure=False) for b in work]
    # On this client's own loop: by default ``as_completed`` waits on the process's default
    # client's loop (the user's own client, say), and a finished batch whose rows are lost
    # with a worker then fails ``result()`` with "bound to a different event loop".
    for future in as_completed(futures, loop=client.loop):
        yield future.result()
