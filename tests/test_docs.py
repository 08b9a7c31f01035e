"""The documentation site builds without a warning (``mkdocs build --strict``): every page,
every snippet of ``examples/`` it includes and every docstring of the API reference, whose
cross-references must all resolve (a stale one is a warning, so it fails here)."""

from __future__ import annotations

import re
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
    # every module of the package has its section, and no reST role is left raw
    for path in sorted((ROOT / "src" / "swarmfield").rglob("*.py")):
        parts = path.relative_to(ROOT / "src").with_suffix("").parts
        module = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        if not any(part.startswith("_") for part in parts[1:]):  # __main__, _pairs
            assert f'id="{module}"' in api, f"{module} is missing from docs/api.md"
    assert not re.search(r":(func|meth|class|mod|data|attr):`", api)
    assert 'href="#swarmfield.model.scenario.load_scenario"' in api  # a resolved cross-reference
    examples = (tmp_path / "examples" / "index.html").read_text(encoding="utf-8")
    assert "run_experiment" in examples and "scenario_from_dict" in examples
    assert '<span class="nc">Straight</span>' in examples  # the custom planner, from examples/
