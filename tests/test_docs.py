"""The documentation site builds without a warning (``mkdocs build --strict``): every page,
every snippet of ``examples/`` it includes and every docstring of the API reference."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parent.parent


def test_docs_site_builds_strictly(tmp_path):
    pytest.importorskip("mkdocstrings", reason="the docs extra is not installed")
    done = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    api = (tmp_path / "api" / "index.html").read_text(encoding="utf-8")
    for name in ("swarmfield.engine.simulate.simulate", "swarmfield.export.replay.replay_figure",
                 "swarmfield.export.missions.simplify"):  # fmt: skip
        assert f'id="{name}"' in api
    examples = (tmp_path / "examples" / "index.html").read_text(encoding="utf-8")
    assert "run_experiment" in examples and "scenario_from_dict" in examples
