"""The worked examples under ``examples/`` run as a user runs them and do what they say."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pyarrow.parquet as pq

EXAMPLES = Path(__file__).parent.parent / "examples"


def _run(name: str, *args: str) -> str:
    done = subprocess.run(
        [sys.executable, str(EXAMPLES / name), *args],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    return done.stdout


def test_table2_example_prints_the_nine_runs_and_the_error():
    out = _run("table2.py")
    rows = [line for line in out.splitlines() if line.startswith("group")]
    assert len(rows) == 9 and all("goal_reached" in r for r in rows)
    assert "error against the paper: rms" in out


def test_custom_scenario_example_reaches_the_goal_and_writes_everything(tmp_path):
    folder = tmp_path / "custom"
    out = _run("custom_scenario.py", str(folder))
    assert out.startswith("goal_reached") and "collisions 0" in out
    names = {p.name for p in folder.iterdir()}
    expected = {"summary.json", "result.npz", "trajectory.png", "replay.html", "uav-3.plan"}
    assert expected <= names  # the test extra has plotly and pymap3d


def test_sweep_example_writes_and_reads_back_every_run(tmp_path):
    folder = tmp_path / "forest"
    out = _run("sweep.py", str(folder))
    table = pq.read_table(folder / "runs.parquet")
    assert table.num_rows == 24
    assert set(table.column("planner").to_pylist()) == {"aapf", "dsa-aapf"}
    assert sorted(set(table.column("planner.k_rep").to_pylist())) == [10, 20, 40]
    assert (folder / "success-k_rep.png").stat().st_size > 10_000
    assert len([line for line in out.splitlines() if line.startswith(("aapf", "dsa-aapf"))]) == 6


def test_custom_planner_example_registers_a_planner_that_flies_and_collides():
    out = _run("custom_planner.py").splitlines()
    assert out[0].startswith("open: goal_reached") and out[0].endswith("engine numpy")
    assert out[1].startswith("example-open: collision (UAV ")
    assert out[2].startswith("example-moving: collision (UAV ")
