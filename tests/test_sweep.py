"""Sweeps: expansion, checks before running, rows equal to single runs, resuming, executors."""

from __future__ import annotations

import math
import os
import signal
import time

import numpy as np
import pyarrow.parquet as pq
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from conftest import interrupt_command
from swarmfield.cli import app
from swarmfield.engine.simulate import simulate
from swarmfield.errors import OutputError, SwarmfieldError, SweepError
from swarmfield.io.yamlio import dump_yaml
from swarmfield.model.scenario import apply_overrides, scenario_from_dict
from swarmfield.studies import sweep as sw
from swarmfield.studies.reproduce import run_experiment
from swarmfield.studies.rows import result_row, validated
from swarmfield.studies.traps import trap_world
from swarmfield.studies.worlds import generate

runner = CliRunner()

#: A cheap sweep: 2 trap worlds x 2 gains x 2 random samples x 2 planners, 0.04 s of flight.
SMALL = {
    "name": "small",
    "world": {"family": "traps", "worlds": 2, "seed": 3, "params": {"uavs": 3}},
    "planners": ["apf", "dsa-aapf"],
    "grid": {"planner.k_rep": [2, 4]},
    "random": {"samples": 2, "seed": 5, "ranges": {"planner.alpha": {"low": 0.1, "high": 0.3}}},
    "set": ["sim.t_max=0.04"],
    "batch": 3,
}


def write(tmp_path, data, name="study.yaml"):
    path = tmp_path / name
    path.write_text(dump_yaml(data), encoding="utf-8")
    return path


def figures(table):
    """Rows without the wall time, which differs from run to run."""
    return table.drop_columns(["wall_time_s"]).to_pylist()


def test_expansion_order_count_and_columns(tmp_path):
    study = sw.load_sweep(write(tmp_path, SMALL))
    runs = list(sw.expand(study))
    assert len(runs) == sw.count_runs(study) == 2 * 2 * 2 * 2
    assert [r["run"] for r in runs] == list(range(16))
    assert [r["world_index"] for r in runs] == [0] * 8 + [1] * 8  # a world's runs together
    assert [r["planner"] for r in runs[:2]] == ["apf", "dsa-aapf"]
    assert {r["planner.k_rep"] for r in runs} == {2, 4}
    alphas = sorted({r["planner.alpha"] for r in runs})
    assert len(alphas) == 2 and all(0.1 <= a <= 0.3 for a in alphas)
    again = list(sw.expand(sw.load_sweep(write(tmp_path, SMALL, "again.yaml"))))
    assert again == runs  # seeded


def test_random_ranges_log_and_integer():
    spec = sw.RandomSpec(
        samples=4000,
        seed=1,
        ranges={
            "a": sw.RangeSpec(low=1, high=100, log=True),
            "b": sw.RangeSpec(low=1, high=3, integer=True),
        },
    )
    points = sw._random_points(spec)
    a = np.log10([p["a"] for p in points])
    assert a.min() >= 0 and a.max() <= 2
    assert abs(np.mean(a < 1) - 0.5) < 0.03  # log-uniform: half the draws below 10
    assert {p["b"] for p in points} == {1, 2, 3} and all(type(p["b"]) is int for p in points)


def test_a_row_is_the_run_of_its_scenario(tmp_path):
    study = sw.load_sweep(write(tmp_path, SMALL))
    run = list(sw.expand(study))[13]
    row = sw.run_batch(study, [run])[0]
    data = trap_world(3, run["world_index"], 3)[1]
    sets = [
        "sim.t_max=0.04",
        f"planner.k_rep={run['planner.k_rep']}",
        f"planner.alpha={run['planner.alpha']!r}",
        f"planner.name={run['planner']}",
    ]
    single = simulate(scenario_from_dict(apply_overrides(data, sets))).summary()
    assert row["t_end"] == single["t_end"] and row["status"] == single["status"]
    assert row["leader_path_length"] == single["path_length"][0]
    assert row["planner.alpha"] == run["planner.alpha"] and row["run"] == 13
    assert row["seed"] == 1 == data["seed"]  # no seeds given: the world's own


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"grid": {"planner.k_att": [1, 2]}}, "grid.planner.k_att = 1: .*unknown key 'k_att'"),
        ({"grid": {"planner.k_rep": [2, -1]}}, "k_rep = -1: .*k_rep: Input should be greater"),
        ({"grid": {"planner.k_rep": [2, "x"]}}, "grid.planner.k_rep: values of mixed kinds"),
        ({"grid": {"family.density": [1]}}, "family.density: family parameters need"),
        ({"grid": {"seed": [1]}}, "seed: give it as seeds"),
        ({"grid": {"planner.name": ["apf"]}}, "planner.name: give it as planners"),
        ({"grid": {"t_end": [1]}}, "t_end: a column of every row"),
        ({"planners": ["apff"]}, "planners: unknown 'apff'"),
        ({"world": {"scenario": "nope.yaml"}}, "nope.yaml: no such file"),
        ({"world": {}}, "world: give exactly one of scenario or family"),
        ({"world": {"family": "forest", "params": {"dens": 1}}}, "family: unknown key 'dens'"),
        ({"random": {"samples": 1, "ranges": {"planner.b": {"low": 2, "high": 1}}}}, "above high"),
        ({"batch": 0}, "batch: Input should be greater"),
        ({"bogus": 1}, "sweep: unknown key 'bogus'"),
    ],
)
def test_bad_sweep_files_fail_before_running_naming_the_key(tmp_path, change, message):
    data = {
        "world": {"scenario": "paper-4.1-group1.yaml"},
        "set": ["sim.t_max=0.01"],
        **change,
    }
    with pytest.raises(SweepError, match=message):
        sw.load_sweep(write(tmp_path, data))


def test_family_parameters_in_the_grid_are_checked_at_both_ends(tmp_path):
    data = {"world": {"family": "forest"}, "grid": {"family.density": [1, 99]}}
    with pytest.raises(SweepError, match=r"family\.density: Input should be less than or equal"):
        sw.load_sweep(write(tmp_path, data))


def test_serial_sweep_resume_after_interrupt_loses_and_doubles_nothing(tmp_path):
    study = sw.load_sweep(write(tmp_path, SMALL))
    whole = sw.run_sweep(study, tmp_path / "whole", jobs=1)
    assert whole.done == 16 and whole.skipped == 0
    reference = sw.read_runs(tmp_path / "whole")

    calls = []

    def stop_after_two(state):
        calls.append(state.done)
        if len(calls) == 3:  # the start, then two batches
            raise KeyboardInterrupt

    out = tmp_path / "cut"
    with pytest.raises(KeyboardInterrupt):
        sw.run_sweep(study, out, jobs=1, progress=stop_after_two)
    kept = sw.done_runs(out)
    assert calls[0] == 0 and len(kept) == calls[2] == 6  # two batches of three (the spec's)
    (out / sw.RUNS / ".part-000000099.parquet.123.tmp").write_bytes(b"half a part")
    with pytest.raises(OutputError, match="add --resume to finish it or --force"):
        sw.run_sweep(study, out, jobs=1)
    ran = []
    again = sw.run_sweep(study, out, jobs=1, resume=True, progress=lambda s: ran.append(s.done))
    assert again.skipped == 6 and ran[0] == 6 and ran[-1] == 16
    assert len(ran) == 1 + 4  # the start, then the 10 missing runs by threes
    assert not list((out / sw.RUNS).glob(".*"))  # the stale half part is gone
    table = sw.read_runs(out)
    assert table.column("run").to_pylist() == list(range(16))
    assert figures(table) == figures(reference)


def test_resume_refuses_another_sweep_and_force_replaces(tmp_path):
    study = sw.load_sweep(write(tmp_path, SMALL))
    out = tmp_path / "out"
    sw.run_sweep(study, out, jobs=1)
    other = sw.load_sweep(write(tmp_path, {**SMALL, "set": ["sim.t_max=0.02"]}, "other.yaml"))
    with pytest.raises(SweepError, match="started by a different sweep"):
        sw.run_sweep(other, out, jobs=1, resume=True)
    with pytest.raises(OutputError, match="not a sweep folder to resume"):
        sw.run_sweep(other, tmp_path / "new", jobs=1, resume=True)
    state = sw.run_sweep(other, out, jobs=1, force=True)
    assert state.skipped == 0 and sw.read_runs(out).num_rows == 16
    done = sw.run_sweep(other, out, jobs=1, resume=True)  # complete: nothing to run
    assert done.skipped == 16


def test_process_pool_rows_equal_serial_rows(tmp_path):
    study = sw.load_sweep(write(tmp_path, SMALL))
    sw.run_sweep(study, tmp_path / "serial", jobs=1)
    sw.run_sweep(study, tmp_path / "pool", jobs=2)
    serial, pool = sw.read_runs(tmp_path / "serial"), sw.read_runs(tmp_path / "pool")
    assert figures(pool) == figures(serial)
    assert pool.schema == serial.schema


def test_table2_sweep_is_the_papers_table2():
    study = sw.load_sweep("table2")
    rows = sw.run_batch(study, list(sw.expand(study)))
    published = {c.label: c.summary["t_end"] for c in run_experiment("table2")}
    ours = {f"{r['world'][-6:]}-{r['planner.controller.s']}": r["t_end"] for r in rows}
    assert ours == published


def test_traps_sweep_is_the_trap_benchmark(tmp_path):
    from swarmfield.studies.traps import run_bench

    study = sw.load_sweep("traps")
    assert sw.count_runs(study) == 600
    assert study.spec.world.model_dump() == {
        "scenario": None, "family": "traps", "worlds": 200, "seed": 0, "params": {"uavs": 5}
    }  # fmt: skip
    assert study.spec.planners == ["apf", "sa-apf", "dsa-aapf"] and not study.spec.set
    # the same runs, shortened alike, through both runners
    short = {**study.spec.model_dump(mode="json"), "set": ["sim.t_max=0.1"]}
    short["world"] = {**short["world"], "worlds": 2}
    rows = sw.run_batch(sw.load_sweep(write(tmp_path, short)), list(sw.expand(study))[:6])
    bench = list(run_bench(["apf", "sa-apf", "dsa-aapf"], 2, 0, jobs=1, sets=["sim.t_max=0.1"]))
    for ours, theirs in zip(rows, bench, strict=True):
        assert ours["planner"] == theirs["planner"] and ours["world_index"] == theirs["index"]
        for key in ("status", "t_end", "steps", "leader_path_length", "escapes", "path_ratio"):
            assert ours[key] == theirs[key]


def test_families_and_scenario_planner_columns(tmp_path):
    data = {
        "world": {"family": "forest", "worlds": 1, "params": {"uavs": 3}},
        "grid": {"family.density": [0.5, 1.0], "family.shape": ["line", "ring"]},
        "set": ["sim.t_max=0.2"],
    }
    study = sw.load_sweep(write(tmp_path, data))
    rows = sw.run_batch(study, list(sw.expand(study)))
    assert [r["planner"] for r in rows] == ["dsa-aapf"] * 4  # the family's own planner
    shapes = [(r["family.density"], r["family.shape"]) for r in rows]
    assert shapes == [(0.5, "line"), (0.5, "ring"), (1.0, "line"), (1.0, "ring")]
    world = generate("forest", 0, 0, {"uavs": 3, "density": 1.0, "shape": "ring"})
    single = result_row(simulate(validated(world, ["sim.t_max=0.2", "seed=0"], "forest")))
    assert rows[3]["t_end"] == single["t_end"] and rows[3]["steps"] == single["steps"]


def until(condition, seconds=60.0):
    """Wait for ``condition()`` to hold, failing the test after ``seconds``."""
    deadline = time.monotonic() + seconds
    while not condition():
        assert time.monotonic() < deadline, "timed out waiting for the cluster"
        time.sleep(0.01)


def test_dask_cluster_losing_a_worker_gives_the_serial_rows(tmp_path):
    distributed = pytest.importorskip("distributed")
    data = {
        "world": {"family": "traps", "worlds": 3, "seed": 1, "params": {"uavs": 3}},
        "planners": ["sa-apf", "dsa-aapf"],
        "set": ["sim.t_max=0.1"],
        "batch": 1,
    }
    study = sw.load_sweep(write(tmp_path, data))
    sw.run_sweep(study, tmp_path / "serial", jobs=1)
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        pids = client.run(os.getpid)
        killed = []

        def held(dask_scheduler):  # (key, worker) of every result in memory, a row a copy
            return [
                (str(t.key), w.address) for t in dask_scheduler.tasks.values()
                if t.state == "memory" for w in t.who_has
            ]  # fmt: skip

        def settled():  # every batch finished, and one copy left of each result
            where = client.run_on_scheduler(held)
            return len(where) == 7 and len({key for key, _ in where}) == 7

        def kill_one(state):
            """After the first batch's rows, once every batch has finished and the active memory
            manager has dropped the copies no task waits for, kill the worker holding the sweep
            itself: the rows it held must be computed again without it."""
            if state.done > 0 and not killed:
                until(settled)
                where = client.run_on_scheduler(held)
                [worker] = {w for key, w in where if not key.startswith("_one_thread_batch")}
                os.kill(pids[worker], signal.SIGKILL)
                killed.append(state.done)
                until(lambda: worker not in client.scheduler_info()["workers"])  # loss known

        sw.run_sweep(
            study, tmp_path / "dask", executor="dask", scheduler=cluster.scheduler_address,
            progress=kill_one,
        )  # fmt: skip
    assert killed == [1]
    dask = sw.read_runs(tmp_path / "dask")
    assert dask.column("run").to_pylist() == list(range(6))
    assert figures(dask) == figures(sw.read_runs(tmp_path / "serial"))


def test_cli_sweep_table_and_plot(tmp_path):
    spec = write(tmp_path, {**SMALL, "random": None, "grid": {"planner.k_rep": [2, 3, 4]}})
    out = tmp_path / "out"
    res = runner.invoke(app, ["sweep", str(spec), "--out", str(out), "-j", "1"])
    assert res.exit_code == 0, res.output
    assert "small: 12 runs" in res.output and f"wrote {out / 'runs.parquet'} (12 rows)" in (
        res.output.replace("\n", "")
    )
    assert len(pq.read_table(out / "runs.parquet")) == 12  # readable as one table
    res = runner.invoke(app, ["sweep", str(spec), "--out", str(out)])
    assert res.exit_code == 2 and "add --resume" in res.output
    res = runner.invoke(app, ["sweep", str(spec), "--out", str(out), "--resume"])
    assert res.exit_code == 0 and "12 kept from before" in res.output.replace("\n", "")
    res = runner.invoke(app, ["sweep-table", str(out), "--by", "planner,planner.k_rep"])
    assert res.exit_code == 0 and res.output.count("dsa-aapf") == 3
    res = runner.invoke(app, ["sweep-table", str(out), "--by", "nope"])
    assert res.exit_code == 2 and "--by: unknown column 'nope'" in res.output
    res = runner.invoke(app, ["sweep-plot", str(out), "--x", "planner.k_rep"])
    assert res.exit_code == 0 and (out / "sweep-success-planner.k_rep.png").stat().st_size > 0
    heat = tmp_path / "heat.svg"
    args = ["--x", "planner.k_rep", "--y", "world_index", "--metric", "t_end", "--out", str(heat)]
    res = runner.invoke(app, ["sweep-plot", str(out), *args])
    assert res.exit_code == 0 and heat.read_text().lstrip().startswith("<?xml")
    for bad, message in (
        (["--x", "k"], "--x: unknown column 'k'"),
        (["--x", "planner.k_rep", "--metric", "status"], "column 'status' is not numeric"),
    ):
        res = runner.invoke(app, ["sweep-plot", str(out), *bad])
        assert res.exit_code == 2 and message in res.output
    res = runner.invoke(app, ["sweep", "nowhere.yaml", "--out", str(tmp_path / "x")])
    assert res.exit_code == 2 and "shipped sweeps: forest-density, table2, traps" in res.output
    res = runner.invoke(app, ["sweep", str(spec), "--out", str(tmp_path / "y"), "--scheduler", "x"])
    assert res.exit_code == 2 and "--scheduler: needs --executor dask" in res.output


def test_line_plot_legend_is_outside_the_data_and_intervals_hold_the_rate(tmp_path):
    from swarmfield.plot.sweep import sweep_figure, wilson

    study = sw.load_sweep(write(tmp_path, {**SMALL, "random": None}))
    sw.run_sweep(study, tmp_path / "out", jobs=1)
    fig = sweep_figure(sw.read_runs(tmp_path / "out"), "planner.k_rep", None, "success", "planner")
    fig.canvas.draw()
    ax = fig.axes[0]
    legend = ax.get_legend().get_window_extent()
    assert legend.x0 >= ax.get_window_extent().x1  # beside the axes, covering nothing
    assert [t.get_text() for t in ax.get_legend().get_texts()] == [
        "planner = apf",
        "planner = dsa-aapf",
    ]
    colours = [line.get_color() for line in ax.get_lines()]
    assert len(set(colours)) == len(colours)
    for k, n in ((0, 10), (3, 10), (10, 10), (0, 0)):
        lo, hi = wilson(k, n)
        assert 0 <= lo <= (k / n if n else 0.5) <= hi <= 1
    from scipy.stats import binomtest

    ci = binomtest(81, 263).proportion_ci(confidence_level=0.95, method="wilson")
    lo, hi = wilson(81, 263)
    assert math.isclose(lo, ci.low, rel_tol=1e-9) and math.isclose(hi, ci.high, rel_tol=1e-9)


def test_ctrl_c_stops_a_sweep_keeps_whole_parts_and_resume_finishes(tmp_path):
    # The numpy engine: compiled, the sixteen runs can all finish before the signal lands.
    spec = write(tmp_path, {**SMALL, "set": ["sim.t_max=0.1", "sim.engine=numpy"], "batch": 1})
    out = tmp_path / "out"
    code, err, took = interrupt_command(
        ["sweep", str(spec), "--out", str(out), "-j", "2"],
        lambda: len(list((out / sw.RUNS).glob("part-*"))) >= 2,
    )
    assert took < 3.0
    assert code == 130, err
    kept = sw.done_runs(out)
    assert 2 <= len(kept) < 16
    assert f"finish with: swarmfield sweep {spec} --out {out} --resume" in err
    assert "Traceback" not in err
    res = runner.invoke(app, ["sweep", str(spec), "--out", str(out), "--resume", "-j", "1"])
    assert res.exit_code == 0, res.output
    assert f"{len(kept)} kept from before" in res.output.replace("\n", "")
    assert sw.read_runs(out).column("run").to_pylist() == list(range(16))


def test_a_damaged_part_is_one_line_naming_it(tmp_path):
    study = sw.load_sweep(write(tmp_path, SMALL))
    sw.run_sweep(study, tmp_path / "out", jobs=1)
    part = sorted((tmp_path / "out" / sw.RUNS).glob("part-*"))[1]
    part.write_bytes(part.read_bytes()[:100])
    with pytest.raises(SweepError, match=rf"{part.name}: cannot be read .*remove it and --resume"):
        sw.read_runs(tmp_path / "out")
    res = runner.invoke(app, ["sweep-table", str(tmp_path / "out")])
    assert res.exit_code == 2 and "cannot be read" in res.output
    part.unlink()
    again = sw.run_sweep(study, tmp_path / "out", jobs=1, resume=True)
    assert again.done - again.skipped == 3  # the removed part's three runs, run again
    assert sw.read_runs(tmp_path / "out").num_rows == 16


def test_a_local_sweep_does_not_import_dask(tmp_path):
    import subprocess
    import sys

    code = (
        "import sys\n"
        "from swarmfield import cli\n"
        "from swarmfield.studies import sweep\n"
        f"s = sweep.load_sweep({str(write(tmp_path, SMALL))!r})\n"
        f"sweep.run_sweep(s, {str(tmp_path / 'out')!r}, jobs=1)\n"
        "assert not {'dask', 'distributed'} & set(sys.modules), 'dask imported'\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert res.returncode == 0, res.stderr


def test_user_text_in_tables_is_shown_as_written(tmp_path):
    data = {**SMALL, "name": "[bold]b[/bold]", "random": None, "grid": {"planner.k_rep": [2]}}
    data["world"] = {**SMALL["world"], "worlds": 1}
    spec = write(tmp_path, data)
    res = runner.invoke(app, ["sweep", str(spec), "--out", str(tmp_path / "o"), "-j", "1"])
    assert res.exit_code == 0, res.output
    assert "[bold]b[/bold]: 2 runs" in res.output


def test_seeds_override_the_worlds_own(tmp_path):
    study = sw.load_sweep(write(tmp_path, {**SMALL, "seeds": [4, 9]}))
    runs = list(sw.expand(study))
    assert len(runs) == 32 and [r["seed"] for r in runs[:4]] == [4, 9, 4, 9]
    row = sw.run_batch(study, [runs[1]])[0]
    assert row["seed"] == 9 and sw.run_data(study, runs[1])[0]["seed"] == 9
    assert [r["seed"] for r in sw.expand(sw.load_sweep(write(tmp_path, SMALL, "b.yaml")))][:2] == [
        None,
        None,
    ]  # resolved per run, from the world


_VALUES = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(10**6), 10**6)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.sampled_from(["forest", "traps", "paper-4.1-group1.yaml", "apf", "planner.k_rep", ""])
    | st.text(max_size=12),
    lambda inner: (
        st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4)
    ),
    max_leaves=12,
)
_KEYS = st.sampled_from(["world", "grid", "random", "planners", "seeds", "set", "batch", "name"])


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_any_damaged_sweep_file_is_one_error_line_or_loads(tmp_path_factory, data):
    """A sweep file damaged at random: one [`SwarmfieldError`][] line, or a sweep whose
    runs expand."""
    spec = {
        "world": {"family": "forest", "worlds": 2, "params": {"uavs": 3}},
        "grid": {"planner.k_rep": [2, 4], "family.density": [0.5]},
        "random": {"samples": 2, "ranges": {"planner.alpha": {"low": 0.1, "high": 0.3}}},
        "planners": ["apf"],
        "seeds": 2,
    }
    for _ in range(data.draw(st.integers(1, 3))):
        key = data.draw(_KEYS)
        if key in spec and isinstance(spec[key], dict) and data.draw(st.booleans()):
            inner = data.draw(st.sampled_from([*spec[key], "bogus"]))
            spec[key] = {**spec[key], inner: data.draw(_VALUES)}
        else:
            spec[key] = data.draw(_VALUES)
    path = tmp_path_factory.mktemp("fuzz") / "s.yaml"
    path.write_text(dump_yaml(spec), encoding="utf-8")
    try:
        study = sw.load_sweep(path)
    except SwarmfieldError as err:
        text = str(err)
        assert "\n" not in text and text.startswith(str(path))
        return
    assert sum(1 for _ in sw.expand(study)) == sw.count_runs(study)


def test_an_unreachable_scheduler_is_one_line_and_leaves_no_folder(tmp_path):
    pytest.importorskip("distributed")
    spec = write(tmp_path, SMALL)
    out = tmp_path / "out"
    args = ["sweep", str(spec), "--out", str(out), "--executor", "dask"]
    res = runner.invoke(app, [*args, "--scheduler", "tcp://127.0.0.1:1"])
    assert res.exit_code == 2 and "--scheduler tcp://127.0.0.1:1: cannot connect" in res.output
    assert not out.exists()


def test_3d_sweep_with_null_path_ratios_prints_its_table_and_plots(tmp_path):
    """A ``forest3d`` sweep cut short, so no run arrives and every path ratio is null: the
    summary table, ``sweep-table`` and ``sweep-plot`` of a null-ratio column still work."""
    spec = write(tmp_path, {
        "name": "short3d",
        "world": {"family": "forest3d", "worlds": 2, "seed": 5, "params": {"uavs": 3}},
        "set": ["sim.t_max=0.1"],
    })  # fmt: skip
    out = tmp_path / "out"
    res = runner.invoke(app, ["sweep", str(spec), "--out", str(out), "-j", "1"])
    assert res.exit_code == 0, res.output
    table = pq.read_table(out / "runs.parquet")
    assert table.column("dim").to_pylist() == [3, 3]
    assert table.column("leader_path_ratio").to_pylist() == [None, None]
    assert "short3d: 2 runs" in res.output and "dsa-aapf" in res.output
    res = runner.invoke(app, ["sweep-table", str(out)])
    assert res.exit_code == 0 and "dsa-aapf" in res.output, res.output
    res = runner.invoke(app, ["sweep-plot", str(out), "--x", "world_index",
                              "--metric", "leader_path_ratio"])  # fmt: skip
    assert res.exit_code == 0, res.output
