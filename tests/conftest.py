"""Shared fixtures: small scenarios built in code, and the shipped scenario files."""

from __future__ import annotations

import copy
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from swarmfield.model.scenario import Scenario, scenario_from_dict

DATA = Path(__file__).parent / "data"
SCENARIOS = Path(__file__).parent.parent / "src" / "swarmfield" / "scenarios"

PAPER_41: dict[str, Any] = {
    "name": "paper-4.1",
    "sim": {"dt": 1e-4, "t_max": 3.0, "tol": 0.01},
    "uavs": {"start": [[1, 11], [1, 16], [1, 4], [1, 21], [1, 1]], "gamma": [1, 3, 5, 3, 3]},
    "formation": {
        "goal": [50, 11],
        "offsets": [[0, 0], [1, -1], [1, 1], [2, -2], [2, 2]],
        "edges": [[1, 2], [1, 4], [1, 5], [2, 3], [3, 4], [4, 5]],
    },
    "obstacles": [{"circle": {"center": [25, 11], "radius": 0.5}}],
    "planner": {
        "name": "aapf",
        "k_att0": 3,
        "k_rep": 3,
        "rho0": 3,
        "alpha": 0.2,
        "b": 0.9,
        "rho_g": 0.2,
        "h": [13, 1.7, 1.7, 1.7, 1.7],
        "tau": [27, 4, 4, 4, 4],
        "controller": {"s": "sat", "phi": "fixed-time"},
    },
}


def pytest_configure(config: pytest.Config) -> None:
    """With pytest-xdist's workers, compile the kernels once, here in the controller before the
    workers start, into the on-disk cache they all read ([`swarmfield.engine.warmup`][] and
    two family worlds): otherwise the first compiled test of each worker compiles its own copy
    (two to three CPU-minutes each). Nothing without numba, in a worker or with ``-n 0``; a
    few seconds once the cache holds the kernels."""
    workers = getattr(config.option, "numprocesses", None)
    if hasattr(config, "workerinput") or workers in (None, 0, "0"):
        return
    try:
        import numba  # noqa: F401
    except ImportError:
        return
    from swarmfield.engine import warmup
    from swarmfield.studies.worlds import generate

    families = []
    for family in ("moving", "forest3d"):
        data = generate(family, 0, 0)
        data["sim"]["t_max"] = 0.5
        families.append(scenario_from_dict(data))
    warmup.build(families)


def make(base: dict[str, Any] | None = None, **sections: Any) -> Scenario:
    """A validated scenario: ``base`` (the 4.1 set-up by default) with sections replaced."""
    data = copy.deepcopy(PAPER_41 if base is None else base)
    for key, value in sections.items():
        data[key] = value
    return scenario_from_dict(data)


def single_uav(start: list[float], goal: list[float], **planner: Any) -> dict[str, Any]:
    """Raw data for one UAV, no obstacles, the classical field with the given parameters."""
    return {
        "sim": {"dt": 1e-4, "t_max": 5.0, "tol": 1e-3},
        "uavs": {"start": [start], "gamma": [1.0]},
        "formation": {"goal": goal},
        "planner": {"name": "apf", **planner},
    }


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


def interrupt_command(args: list[str], ready: Callable[[], bool]) -> tuple[int, str, float]:
    """Run ``python -m swarmfield ARGS``, press Ctrl-C (SIGINT) once ``ready()`` holds (or
    after a minute), and return its exit code, its stderr and how long it took to stop."""
    child = subprocess.Popen(
        [sys.executable, "-m", "swarmfield", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.monotonic() + 60
    while not ready() and time.monotonic() < deadline:
        time.sleep(0.05)
    start = time.monotonic()
    child.send_signal(signal.SIGINT)
    _, err = child.communicate(timeout=60)
    return child.returncode, err, time.monotonic() - start
