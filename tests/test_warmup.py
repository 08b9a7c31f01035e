"""The first run before the compiled engine is built: ``run`` takes numpy and has the engine
built in the background (``swarmfield.engine.warmup``); one build at a time."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from typer.testing import CliRunner

from conftest import SCENARIOS
from swarmfield.cli import app, runs
from swarmfield.engine import warmup
from swarmfield.engine.compiled import loop as compiled

pytest.importorskip("numba")

runner = CliRunner()
DEMO = str(SCENARIOS / "paper-4.1-group3.yaml")


@pytest.fixture
def not_built(monkeypatch):
    """The engine's cache as after a fresh install; the builds asked for, recorded."""
    started: list[bool] = []
    monkeypatch.setattr(compiled, "cached", lambda: False)
    monkeypatch.setattr(warmup, "start", lambda: started.append(True) or True)
    return started


def _engine(out) -> str:
    return json.loads((out / "summary.json").read_text())["engine"]


def test_a_first_small_run_takes_numpy_and_starts_the_build(tmp_path, not_built):
    res = runner.invoke(app, ["run", DEMO, "--out", str(tmp_path / "r")])
    assert res.exit_code == 0, res.output
    assert "not built on this machine yet: this run takes the numpy engine" in res.output
    assert not_built == [True]
    assert _engine(tmp_path / "r") == "numpy"


def test_a_large_first_run_compiles_in_the_foreground(tmp_path, not_built, monkeypatch):
    monkeypatch.setattr(runs, "NUMPY_FIRST", 0)
    res = runner.invoke(app, ["run", DEMO, "--out", str(tmp_path / "r")])
    assert res.exit_code == 0, res.output
    assert "compiling the engine (once" in res.output
    assert not_built == []
    assert _engine(tmp_path / "r") == "compiled"


def test_an_asked_for_engine_is_the_engine_that_runs(tmp_path, not_built):
    for engine in ("compiled", "numpy"):
        out = tmp_path / engine
        res = runner.invoke(app, ["run", DEMO, "--out", str(out), "--set", f"sim.engine={engine}"])
        assert res.exit_code == 0, res.output
        assert "numpy engine (the same result)" not in res.output
        assert _engine(out) == engine
    assert not_built == []


def test_once_built_no_line_and_no_build(tmp_path, monkeypatch):
    monkeypatch.setattr(warmup, "start", lambda: pytest.fail("a build was started"))
    monkeypatch.setattr(compiled, "cached", lambda: True)
    res = runner.invoke(app, ["run", DEMO, "--out", str(tmp_path / "r")])
    assert res.exit_code == 0, res.output
    assert "compiling" not in res.output and "numpy engine" not in res.output
    assert _engine(tmp_path / "r") == "compiled"


@pytest.mark.skipif(sys.platform == "win32", reason="the lock is a POSIX file lock")
def test_one_build_at_a_time(tmp_path, monkeypatch):
    lock = tmp_path / "build.lock"
    monkeypatch.setattr(warmup, "_lock_path", lambda: lock)
    assert not warmup.running()
    # a build in another process holds the lock: no second one starts, and this one waits
    holder = subprocess.Popen(
        [sys.executable, "-c", (
            "import fcntl, sys, time; f = open(sys.argv[1], 'a'); "
            "fcntl.flock(f, fcntl.LOCK_EX); print('held', flush=True); time.sleep(30)"
        ), str(lock)],
        stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert holder.stdout.readline().strip() == "held"
        assert warmup.running()
        monkeypatch.setattr(warmup.subprocess, "Popen", lambda *a, **k: pytest.fail("started"))
        assert warmup.start() is False
    finally:
        holder.kill()
        holder.wait()
    assert not warmup.running()


def test_the_build_runs_every_world(monkeypatch):
    ran: list[str] = []
    monkeypatch.setattr(compiled, "simulate_compiled", lambda sc: ran.append(sc.name))
    monkeypatch.setattr(compiled, "simulate_batch", lambda scs: ran.append(f"batch {len(scs)}"))
    warmup.build()
    assert len(ran) == len(warmup.WORLDS) + 1 and ran[-1] == "batch 2"
    assert all(sc.sim.engine == "compiled" for sc in warmup.worlds())
