"""The command line as a user runs it: exit codes, files written, one-line errors."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from conftest import DATA
from swarmfield.cli import app
from swarmfield.studies.reproduce import scenario_path

runner = CliRunner()
GROUP3 = str(scenario_path("paper-4.1-group3.yaml"))
#: The installed console script, beside this Python.
SCRIPT = str(Path(sys.executable).parent / "swarmfield")


def test_run_writes_results_and_exits_0_on_goal(tmp_path):
    out = tmp_path / "demo"
    res = runner.invoke(
        app, ["run", GROUP3, "--out", str(out), "--set", "planner.controller.s=sign"]
    )
    assert res.exit_code == 0, res.output
    assert "goal_reached" in res.output and f"wrote {out}" in res.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["reached"] is True and summary["controller"] == "sign/fixed-time"
    assert (out / "result.npz").exists() and (out / "scenario.yaml").exists()


def test_run_exits_1_when_the_goal_is_not_reached(tmp_path):
    res = runner.invoke(
        app, ["run", GROUP3, "--planner", "apf", "--set", "sim.t_max=0.2", "--set", "sim.dt=1e-4"]
    )
    assert res.exit_code == 1
    assert "stalled" in res.output  # apf, held behind the obstacle


def test_quiet_prints_nothing():
    res = runner.invoke(app, ["run", GROUP3, "-q", "--set", "sim.t_max=0.01"])
    assert res.exit_code == 1 and res.output == ""


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["--set", "uavs.gamma=[1, 2]"], "uavs.gamma: has 2 values but there are 5 UAVs"),
        (["--planner", "aapff"], "did you mean 'aapf'?"),
        (["--set", "sim.dt"], "expected key.path=value"),
    ],
)
def test_bad_input_exits_2_with_one_line(args, expected):
    res = runner.invoke(app, ["run", GROUP3, *args])
    assert res.exit_code == 2
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and expected in lines[0]


def test_missing_scenario_file_exits_2(tmp_path):
    res = runner.invoke(app, ["run", str(tmp_path / "none.yaml")])
    assert res.exit_code == 2 and "cannot read" in res.output


def test_validate_and_planners():
    res = runner.invoke(app, ["validate", str(DATA / "issue-example.yaml")])
    assert res.exit_code == 0 and "ok (5 UAVs, 2D, 1 obstacle, planner aapf)" in res.output
    res = runner.invoke(app, ["planners"])
    assert res.exit_code == 0 and "apf" in res.output and "aapf" in res.output
    # plain text: no markup of the docstrings, no line wider than a terminal
    assert "``" not in res.output and ":func:" not in res.output and "][" not in res.output
    assert "uses: k_att0, k_rep, rho0" in res.output
    assert max(len(line) for line in res.output.splitlines()) <= 100


def test_reproduce_complex_prints_ours_beside_the_paper(tmp_path):
    res = runner.invoke(app, ["reproduce", "complex", "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    assert "0.131" in res.output and "complex-sat" in res.output
    rows = json.loads((tmp_path / "comparison.json").read_text())
    assert rows[0]["paper_t_end"] == 0.131 and rows[0]["status"] == "goal_reached"
    assert (tmp_path / "complex-sat" / "summary.json").exists()


def test_reproduce_exits_0_when_only_baselines_are_trapped(monkeypatch):
    """A trapped baseline is the expected result: exit 0, and no error against the paper for
    a run that did not reach the goal."""
    from swarmfield.studies import paper
    from swarmfield.studies.reproduce import EXPERIMENTS, Case

    path = scenario_path("paper-4.3-left-open.yaml")
    published = paper.ESCAPE["left-open"]
    cases = [
        Case("apf", path, ["planner.name=apf", "sim.t_max=0.2"], published, expected=False),
        Case("dsa-aapf", path, ["sim.dt=2e-4"], published),
    ]
    monkeypatch.setitem(EXPERIMENTS, "escape", lambda: iter(cases))
    res = runner.invoke(app, ["reproduce", "escape"])
    assert res.exit_code == 0, res.output
    apf_row = next(line for line in res.output.splitlines() if line.startswith("│ apf"))
    assert "stalled" in apf_row and "%" not in apf_row
    # The same with the paper's method failing: exit 1, and the run is named.
    cases[1] = Case("dsa-aapf", path, ["sim.dt=2e-4", "sim.t_max=0.05"], published)
    res = runner.invoke(app, ["reproduce", "escape"])
    assert res.exit_code == 1 and "did not reach the goal: dsa-aapf" in res.output


def test_reproduce_unknown_experiment_exits_2():
    res = runner.invoke(app, ["reproduce", "table3"])
    assert res.exit_code == 2 and "expected one of ['table2', 'complex', 'escape']" in res.output


def test_console_script_is_installed():
    res = subprocess.run(
        [sys.executable, "-m", "swarmfield", "--help"], capture_output=True, text=True, check=False
    )
    assert res.returncode == 0 and "reproduce" in res.stdout


def test_bench_traps_writes_one_row_per_run(tmp_path):
    import pyarrow.parquet as pq

    res = runner.invoke(
        app,
        [
            "bench",
            "traps",
            "--planners",
            "apf,dsa-aapf",
            "--n",
            "2",
            "--seed",
            "4",
            "--jobs",
            "1",
            "--out",
            str(tmp_path),
        ],
    )
    assert res.exit_code == 0, res.output
    assert "dsa-aapf" in res.output and "leader path" in res.output
    table = pq.read_table(tmp_path / "runs.parquet").to_pylist()
    assert len(table) == 4
    assert {r["planner"] for r in table} == {"apf", "dsa-aapf"}
    expected = {"construction", "opening", "status", "t_end", "leader_path_length"}
    assert expected | {"path_ratio", "leader_path_ratio", "worst_path_ratio"} <= set(table[0])
    for row in table:  # a ratio per UAV where the goal was reached, none where not
        assert (row["path_ratio"] is None) != row["reached"]
        assert row["reached"] is False or len(row["path_ratio"]) == 5


def test_bench_traps_rejects_unknown_planners():
    res = runner.invoke(app, ["bench", "traps", "--planners", "apf,dsaaapf", "--n", "1"])
    assert res.exit_code == 2 and "unknown 'dsaaapf' (did you mean 'dsa-aapf'?)" in res.output


def test_run_with_plot_then_plot_field_and_animate(tmp_path):
    out = tmp_path / "run"
    res = runner.invoke(app, ["run", GROUP3, "--out", str(out), "--plot"])
    assert res.exit_code == 0, res.output
    assert all((out / f"{n}.png").stat().st_size > 0 for n in ("trajectory", "deviation", "speed"))
    res = runner.invoke(app, ["plot", str(out), "--format", "svg"])
    assert res.exit_code == 0 and "trajectory.svg" in res.output
    assert (out / "speed.svg").read_text().lstrip().startswith("<?xml")
    res = runner.invoke(app, ["animate", str(out), "--out", str(tmp_path / "a.gif"), "--fps", "5"])
    assert res.exit_code == 0 and "frames at 5 fps" in res.output
    field = tmp_path / "field.png"
    trap = str(scenario_path("paper-4.3-left-open.yaml"))
    res = runner.invoke(app, ["field", trap, "--out", str(field), "--resolution", "60"])
    assert res.exit_code == 0 and field.exists() and "local minima: (" in res.output


def test_plot_errors_exit_2(tmp_path):
    res = runner.invoke(app, ["plot", str(tmp_path)])
    assert res.exit_code == 2 and "not a run folder" in res.output
    res = runner.invoke(app, ["run", GROUP3, "--plot"])
    assert res.exit_code == 2 and "--plot: give --out DIR" in res.output
    res = runner.invoke(app, ["animate", str(tmp_path), "--out", str(tmp_path / "a.avi")])
    assert res.exit_code == 2 and "expected a .gif or .mp4" in res.output
    res = runner.invoke(app, ["field", str(scenario_path("example-3d.yaml"))])
    assert res.exit_code == 2 and "field maps are 2D" in res.output


def test_reproduce_out_writes_figures_and_a_report(tmp_path):
    res = runner.invoke(app, ["reproduce", "complex", "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    report = (tmp_path / "report.md").read_text()
    assert "0.131" in report and "](complex-sat/trajectory.png)" in report
    assert (tmp_path / "complex-sat" / "trajectory.png").exists()
    assert (tmp_path / "complex-sat" / "deviation.png").exists()


def test_compare_flies_every_world_and_writes_the_table(tmp_path):
    import pyarrow.parquet as pq

    pytest.importorskip("pyrvo", reason="the orca variant needs the peers extra (pyrvo)")
    out = tmp_path / "cmp"
    args = ["compare", "--traps", "1", "--variants", "dsa-aapf,dsa-aapf+sep,orca"]
    res = runner.invoke(app, [*args, "--jobs", "1", "--out", str(out)])
    assert res.exit_code == 0, res.output
    rows = pq.read_table(out / "runs.parquet").to_pylist()
    assert {(r["world"], r["variant"]) for r in rows} == {
        (w, v)
        for w in ("open", "crossing", "moving", "traps")
        for v in ("dsa-aapf", "dsa-aapf+sep", "orca")
    }
    by = {(r["world"], r["variant"]): r for r in rows}
    # Every variant flies with the safety filter and no guard: nothing touches, whatever the
    # planner (without the filter dsa-aapf's bodies meet on the crossing).
    assert all(r["collisions"] == 0 and r["uav_collisions"] == 0 for r in rows)
    assert by["crossing", "dsa-aapf+sep"]["reached"] and by["crossing", "orca"]["reached"]
    table = (out / "table.md").read_text().splitlines()
    assert table[0].startswith("| world | variant | reached |") and len(table) == 2 + 12
    assert any(line.startswith("| crossing | dsa-aapf+sep | 1/1 | 0 | 0 |") for line in table)
    again = runner.invoke(app, [*args, "--out", str(out)])
    assert again.exit_code == 2 and "--force" in again.output


def test_compare_rejects_unknown_variants():
    res = runner.invoke(app, ["compare", "--variants", "dsa-aapf,rvo"])
    assert res.exit_code == 2 and "--variants: unknown 'rvo'" in res.output


def test_animate_writes_into_the_run_folder_by_default(tmp_path):
    out = tmp_path / "run"
    res = runner.invoke(app, ["run", GROUP3, "-q", "--out", str(out), "--set", "sim.t_max=0.02"])
    res = runner.invoke(app, ["animate", str(out), "--fps", "2"])
    assert res.exit_code == 0, res.output
    assert (out / "run.gif").stat().st_size > 0 and f"wrote {out / 'run.gif'}" in res.output


def test_version_prints_the_package_version():
    from swarmfield import __version__

    res = runner.invoke(app, ["--version"])
    assert res.exit_code == 0 and res.output.strip() == f"swarmfield {__version__}"
    from importlib.metadata import version

    assert version("swarmfield") == __version__  # one version, read by the build


def test_shell_completion_completes_commands_and_options():
    env = {"_SWARMFIELD_COMPLETE": "complete_bash", "COMP_CWORD": "1"}
    done = subprocess.run(
        [SCRIPT],
        env={**os.environ, **env, "COMP_WORDS": "swarmfield rep"},
        capture_output=True,
        text=True,
    )
    assert done.stdout.split() == ["reproduce"]
    env.update(COMP_CWORD="2", COMP_WORDS="swarmfield run --pl")
    done = subprocess.run(
        [SCRIPT],
        env={**os.environ, **env},
        capture_output=True,
        text=True,
    )
    assert done.stdout.split() == ["--planner", "--plot"]
    # typer detects the shell from the parent process: run it from bash, as a user would
    # (the trailing command keeps bash from exec-ing the script in its own place)
    done = subprocess.run(
        ["bash", "-c", f"'{SCRIPT}' --show-completion; exit $?"], capture_output=True, text=True
    )
    assert (
        done.returncode == 0
        and "complete -o default -F _swarmfield_completion swarmfield" in done.stdout
    )


@pytest.mark.parametrize(
    "command", [[], ["run"], ["view"], ["export"], ["sweep"], ["bench", "traps"]]
)
def test_help_shows_flags_without_a_value_type(command):
    res = runner.invoke(app, [*command, "--help"], terminal_width=200)
    assert res.exit_code == 0
    assert "<bool>" not in res.output and "--help" in res.output


@pytest.mark.parametrize(
    ("command", "default"),
    [
        (["animate"], "RUN_DIR/run.gif"),
        (["view"], "RUN_DIR/replay.html"),
        (["export"], "RUN_DIR/missions-FORMAT"),
        (["bench", "world"], "trap.yaml for traps, else FAMILY.yaml"),
        (["sweep-plot"], "FOLDER/sweep-METRIC-X(-Y).png"),
    ],
)
def test_help_shows_the_default_output_of_each_command(command, default):
    """Rich reads ``[default: ...]`` in a help text as markup and drops it; the defaults
    that depend on the input are given to typer as default texts instead."""
    res = runner.invoke(app, [*command, "--help"], env={"COLUMNS": "200"})
    assert res.exit_code == 0 and f"[default: ({default})]" in res.output


def test_status_prints_as_its_value():
    from swarmfield import Status

    assert str(Status.GOAL_REACHED) == "goal_reached" and f"{Status.TIMEOUT}" == "timeout"
    assert json.dumps({"s": Status.COLLISION}) == '{"s": "collision"}'


@pytest.mark.parametrize(
    ("origin", "expected"),
    [
        (
            {"url": "file:///src/clone", "dir_info": {"editable": True}},
            "pip install -e '/src/clone[view]'",
        ),
        ({"url": "file:///tmp/my%20copy", "dir_info": {}}, "pip install '/tmp/my copy[view]'"),
        (
            {"url": "https://example.org/swarmfield.whl", "archive_info": {}},
            "pip install 'swarmfield[view]'",
        ),
        (None, "pip install 'swarmfield[view]'"),
    ],
)
def test_install_hints_fit_the_installation(monkeypatch, origin, expected):
    import importlib.metadata

    from swarmfield.errors import install_command

    class Dist:
        def read_text(self, name):
            assert name == "direct_url.json"
            return None if origin is None else json.dumps(origin)

    monkeypatch.setattr(importlib.metadata, "distribution", lambda name: Dist())
    assert install_command("view") == expected


def test_this_installation_gets_its_own_hint():
    from importlib.metadata import distribution

    from swarmfield.errors import install_command

    origin = json.loads(distribution("swarmfield").read_text("direct_url.json") or "{}")
    hint = install_command("video")
    if origin.get("dir_info", {}).get("editable"):
        assert hint.startswith("pip install -e '/") and hint.endswith("[video]'")
