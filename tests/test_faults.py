"""Faults as a user meets them: the one error path of the command line, all-or-nothing output
folders (checked before any simulation, replaced only with --force, never half-written even
under SIGKILL), damaged run folders, Ctrl-C."""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from conftest import interrupt_command, make
from swarmfield.cli import app
from swarmfield.engine import simulate as engine_simulate
from swarmfield.engine.simulate import simulate
from swarmfield.errors import RunFolderError
from swarmfield.io.folders import MARKER
from swarmfield.results.result import Result
from swarmfield.studies.reproduce import scenario_path

runner = CliRunner()
GROUP3 = str(scenario_path("paper-4.1-group3.yaml"))
SHORT = ["--set", "sim.t_max=0.02"]


def _no_simulation(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("the simulation ran before the output was checked")

    monkeypatch.setattr(engine_simulate, "simulate", refuse)  # runs imports it when it runs


@pytest.mark.parametrize(
    ("make_out", "expected"),
    [
        (lambda p: (p / "f").touch() or p / "f", "exists and is not a folder"),
        (lambda p: (p / "f").touch() or p / "f" / "run", "is a file, not a folder"),
        (
            lambda p: (p / "d").mkdir() or (p / "d" / "notes.txt").touch() or p / "d",
            "a non-empty folder swarmfield did not write",
        ),
    ],
)
def test_a_bad_out_is_refused_before_the_simulation(tmp_path, monkeypatch, make_out, expected):
    _no_simulation(monkeypatch)
    res = runner.invoke(app, ["run", GROUP3, "--out", str(make_out(tmp_path)), "--force"])
    assert res.exit_code == 2 and expected in res.output, res.output


def test_a_read_only_parent_is_refused_before_the_simulation(tmp_path, monkeypatch):
    _no_simulation(monkeypatch)
    access = os.access  # a non-root user sees this for a folder with mode 0o500

    monkeypatch.setattr(os, "access", lambda p, mode: Path(p) != tmp_path and access(p, mode))
    res = runner.invoke(app, ["run", GROUP3, "--out", str(tmp_path / "run")])
    assert res.exit_code == 2 and f"cannot write in {tmp_path} (permission denied)" in res.output


def test_an_earlier_run_is_replaced_only_with_force_and_wholly(tmp_path):
    out = tmp_path / "run"
    assert runner.invoke(app, ["run", GROUP3, "--out", str(out), "--plot", *SHORT]).exit_code == 1
    assert (out / "speed.png").is_file() and (out / MARKER).is_file()
    res = runner.invoke(app, ["run", GROUP3, "--out", str(out), *SHORT])
    assert res.exit_code == 2 and "add --force to replace it" in res.output
    longer = ["--set", "sim.t_max=0.03"]
    res = runner.invoke(app, ["run", GROUP3, "--out", str(out), "--force", *longer])
    assert res.exit_code == 1, res.output
    assert not (out / "speed.png").exists()  # no stale figures beside the new summary
    assert json.loads((out / "summary.json").read_text())["t_end"] == pytest.approx(0.03)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # no staging left over


def test_field_refuses_a_folder_as_out(tmp_path, monkeypatch):
    res = runner.invoke(app, ["field", GROUP3, "--out", str(tmp_path)])
    assert res.exit_code == 2 and "expected a .png or .svg or .pdf file" in res.output


def test_an_internal_error_is_one_line_and_exit_3_and_debug_shows_it(tmp_path, monkeypatch):
    def boom(*args, **kwargs):
        raise RuntimeError("something\nbroke")

    monkeypatch.setattr(engine_simulate, "simulate", boom)  # runs imports it when it runs
    res = runner.invoke(app, ["run", GROUP3])
    assert res.exit_code == 3
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and "internal error (a bug in swarmfield): RuntimeError" in lines[0]
    assert "--debug" in lines[0] and "Traceback" not in res.output
    res = runner.invoke(app, ["--debug", "run", GROUP3])
    assert isinstance(res.exception, RuntimeError)


def test_ctrl_c_in_a_run_writes_nothing(tmp_path, monkeypatch):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(engine_simulate, "simulate", interrupted)  # runs imports it when it runs
    res = runner.invoke(app, ["run", GROUP3, "--out", str(tmp_path / "run")])
    assert res.exit_code == 130 and "interrupted: nothing was written" in res.output
    assert list(tmp_path.iterdir()) == []


# --- damaged run folders -----------------------------------------------------------------


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    run = tmp_path_factory.mktemp("saved") / "run"
    simulate(make(sim={"dt": 1e-4, "t_max": 0.01})).save(run)
    return run


def _npz(run, change):
    with np.load(run / "result.npz", allow_pickle=False) as data:
        arrays = dict(data)
    change(arrays)
    np.savez(run / "result.npz", **arrays)


DAMAGE = {
    "truncated npz": (
        lambda r: (r / "result.npz").write_bytes((r / "result.npz").read_bytes()[:500]),
        "result.npz: damaged",
    ),
    "empty npz": (lambda r: (r / "result.npz").write_bytes(b""), "result.npz: damaged"),
    "missing array": (lambda r: _npz(r, lambda a: a.pop("u")), "no array 'u'"),
    "object array": (
        lambda r: _npz(r, lambda a: a.update(X=a["X"].astype(object))),
        "X holds Python objects",
    ),
    "wrong shape": (
        lambda r: _npz(r, lambda a: a.update(X=np.zeros((3, 9, 2)))),
        "X is float64 (3, 9, 2), expected float64",
    ),
    "huge declared array": (
        lambda r: _npz(r, lambda a: a.update(t=np.zeros(10**6))),
        "the summary allows 1 to",
    ),
    "forged step count": (
        lambda r: (r / "summary.json").write_text(
            (r / "summary.json").read_text().replace('"steps": 100', '"steps": 100000000')
        ),
        "summary.json says 100000000 steps; its scenario allows 100",
    ),
    "bad JSON": (lambda r: (r / "summary.json").write_text("{"), "not a summary written"),
    "NaN in JSON": (
        lambda r: (r / "summary.json").write_text(
            (r / "summary.json").read_text().replace('"t_end": 0.01', '"t_end": NaN')
        ),
        "NaN is not JSON",
    ),
    "unknown status": (
        lambda r: (r / "summary.json").write_text(
            (r / "summary.json").read_text().replace('"timeout"', '"weird"')
        ),
        "status: Value error, unknown status 'weird'",
    ),
    "python tag": (
        lambda r: (r / "scenario.yaml").write_text("x: !!python/object:os.system ls\n"),
        "could not determine a constructor",
    ),
    "missing file": (lambda r: (r / "scenario.yaml").unlink(), "missing scenario.yaml"),
}


@pytest.mark.parametrize("damage", DAMAGE)
def test_a_damaged_run_folder_is_one_line_for_plot_and_animate(tmp_path, saved, damage):
    run = tmp_path / "run"
    run.mkdir()
    for f in saved.iterdir():
        (run / f.name).write_bytes(f.read_bytes())
    change, expected = DAMAGE[damage]
    change(run)
    with pytest.raises(RunFolderError, match=None) as err:
        Result.load(run)
    assert expected in str(err.value), str(err.value)
    for command in (["plot", str(run)], ["animate", str(run), "--out", str(tmp_path / "a.gif")]):
        res = runner.invoke(app, command)
        assert res.exit_code == 2 and expected in res.output, res.output


def test_summary_json_is_strict_json(saved):
    text = (saved / "summary.json").read_text()

    def refuse(constant):
        raise AssertionError(f"{constant} in summary.json")

    summary = json.loads(text, parse_constant=refuse)
    assert summary["min_obstacle_clearance"] is not None


def test_a_run_without_obstacles_writes_null_not_infinity(tmp_path):
    r = simulate(make(obstacles=[], sim={"dt": 1e-4, "t_max": 0.01}))
    r.save(tmp_path / "run")
    text = (tmp_path / "run" / "summary.json").read_text()
    assert "Infinity" not in text and json.loads(text)["min_obstacle_clearance"] is None
    assert Result.load(tmp_path / "run").min_obstacle_clearance == np.inf


# --- real processes: SIGKILL mid-save, Ctrl-C mid-batch ----------------------------------

SAVER = """
import sys
from swarmfield.results.result import Result
a, b = Result.load(sys.argv[1]), Result.load(sys.argv[2])
print("ready", flush=True)
i = 0
while True:
    (a, b)[i % 2].save(sys.argv[3], force=True)
    i += 1
"""


def test_sigkill_mid_save_leaves_the_old_run_or_the_new_one(tmp_path):
    runs = []
    for k, t_max in enumerate((0.01, 0.02)):
        runs.append(tmp_path / f"src{k}")
        simulate(make(sim={"dt": 1e-4, "t_max": t_max})).save(runs[-1])
    t_ends = {0.01, 0.02}
    target = tmp_path / "target"
    Result.load(runs[0]).save(target)
    rng = random.Random(0)
    mid_save = 0
    for _ in range(12):
        child = subprocess.Popen(
            [sys.executable, "-c", SAVER, str(runs[0]), str(runs[1]), str(target)],
            stdout=subprocess.PIPE,
            text=True,
        )
        assert child.stdout.readline().strip() == "ready"
        time.sleep(rng.uniform(0.0, 0.3))
        child.send_signal(signal.SIGKILL)
        child.wait()
        back = Result.load(target)  # complete: every file consistent with the others
        assert back.t_end in t_ends
        assert json.loads((target / "summary.json").read_text())["t_end"] == back.t_end
        mid_save += any(p.name.startswith(".target.staging-") for p in tmp_path.iterdir())
    assert mid_save >= 3  # kills did land mid-save (a killed writer leaves its staging folder)
    Result.load(runs[1]).save(target, force=True)
    leftovers = [p.name for p in tmp_path.iterdir() if p.name.startswith(".")]
    assert leftovers == []  # killed writers' staging folders were cleaned by the next save


def test_ctrl_c_stops_a_batch_fast_and_keeps_the_finished_rows(tmp_path):
    out = tmp_path / "bench"
    # all three planners on 3,000 worlds: minutes of runs on two idle cores (the 600 runs of
    # `--n 200` end within 20 s since the compiled engine's steps allocate nothing)
    args = ["bench", "traps", "--n", "3000", "--jobs", "2"]
    # Ctrl-C once the first rows are in the folder being staged (the table's file appears with
    # its first row group), however loaded the machine is
    code, err, took = interrupt_command(
        [*args, "--out", str(out)], lambda: any(tmp_path.rglob("runs.parquet"))
    )
    assert took < 3.0
    assert code == 130, err
    rows = pq.read_table(out / "runs.parquet").num_rows
    assert 0 < rows < 9000
    assert f"interrupted after {rows} of 9000 runs; finished rows kept in --out" in err
    marker = json.loads((out / MARKER).read_text())
    assert marker["complete"] is False and marker["runs"] == rows


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["run"], "error: Missing argument 'SCENARIO'. (see 'python -m swarmfield run --help')"),
        (["run", GROUP3, "--fps", "3"], "error: No such option: --fps"),
        (["bench", "traps", "--n", "0"], "error: Invalid value for '--n'"),
        (["nosuch"], "error: No such command 'nosuch'."),
        (["run", GROUP3, "--set", "sim.t_max=1:30"], "(got '1:30')"),
        (["bench", "traps", "--planners", "apf,nope"], "error: --planners: unknown 'nope'"),
        (["reproduce", "tabel2"], "error: experiment: unknown 'tabel2'"),
    ],
)
def test_usage_errors_are_one_line_and_exit_2(args, expected):
    """Through the real entry point (a subprocess), as a user's shell sees it."""
    res = subprocess.run(
        [sys.executable, "-m", "swarmfield", *args], capture_output=True, text=True, timeout=120
    )
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and expected in lines[0], res.stderr


def test_a_closed_or_full_standard_output_is_not_a_bug():
    command = [sys.executable, "-m", "swarmfield", "planners"]
    closed = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    closed.stdout.close()
    assert closed.wait(timeout=60) == 141 and closed.stderr.read() == b""
    with open("/dev/full", "w") as full:
        res = subprocess.run(command, stdout=full, stderr=subprocess.PIPE, text=True, timeout=60)
    assert res.returncode == 2
    assert res.stderr.strip() == "error: cannot write the output (No space left on device)"


@pytest.mark.parametrize("exchange", [True, False], ids=["renameat2", "two renames"])
def test_publishing_replaces_wholly_with_or_without_an_atomic_exchange(
    tmp_path, monkeypatch, exchange
):
    from swarmfield.io import folders

    if not exchange:
        monkeypatch.setattr(folders, "_renameat2", None)
    out = tmp_path / "out"
    with folders.staged(out, marker={"kind": "test"}) as stage:
        (stage / "old.txt").write_text("old")
    with folders.staged(out, force=True, marker={"kind": "test"}) as stage:
        (stage / "new.txt").write_text("new")
    assert sorted(p.name for p in out.iterdir()) == [MARKER, "new.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]
