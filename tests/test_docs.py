"""The documentation site builds without a warning (``mkdocs build --strict``): every page,
every snippet of ``examples/`` it includes and every docstring of the API reference, whose
cross-references must all resolve (a stale one is a warning, so it fails here). The outputs the
pages quote are what the snippets and commands print, and the install page's claims hold."""

from __future__ import annotations

import os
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


#: The figures of a quoted output that change from one run to the next: the words after these
#: are not compared.
VARYING = ("wall",)


def _blocks(page: str, marker: str) -> list[tuple[str, str]]:
    """The fenced blocks of a page that follow ``<!-- MARKER... -->``: the text after the
    marker's name, and the block's lines."""
    pattern = rf"<!-- {marker}:?(.*?) -->\n```\w*\n(.*?)\n```"
    return [(m.group(1).strip(), m.group(2)) for m in re.finditer(pattern, page, re.DOTALL)]


def _same(shown: str, printed: str) -> bool:
    """A quoted line against a printed one, word by word: a number matches when rounded to
    the digits the page shows, any other word exactly; words after `VARYING` are skipped."""
    quoted, got = shown.split(), printed.split()
    for k, word in enumerate(quoted):
        if k > 0 and quoted[k - 1] in VARYING:
            return len(got) >= k
        if k >= len(got):
            return False
        number = re.fullmatch(r"(\(?)(-?\d+\.?(\d*))([),]*)", word)
        if number is None:
            if word != got[k]:
                return False
            continue
        value = re.fullmatch(r"\(?(-?\d+\.?\d*(?:e-?\d+)?)[),]*", got[k])
        if value is None or round(float(value.group(1)), len(number.group(3))) != float(
            number.group(2)
        ):
            return False
    return len(quoted) == len(got)


@pytest.fixture
def docs_folder(tmp_path, monkeypatch):
    """An empty working folder where ``scenarios/`` is the shipped one, as in a clone."""
    (tmp_path / "scenarios").symlink_to(ROOT / "src" / "swarmfield" / "scenarios")
    monkeypatch.chdir(tmp_path)
    return tmp_path


def test_quoted_python_output_is_what_the_snippet_prints(docs_folder):
    """Each ``<!-- output-checked -->`` Python block of the guide runs, and every line of it
    ``print(...)  # EXPECTED`` prints what its comment says."""
    blocks = _blocks((ROOT / "docs" / "guide.md").read_text(encoding="utf-8"), "output-checked")
    assert blocks
    for _, code in blocks:
        shown = [line.split("# ", 1)[1] for line in code.splitlines() if "print(" in line]
        done = subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False
        )
        assert done.returncode == 0, done.stderr[-2000:]
        printed = done.stdout.splitlines()
        assert len(printed) == len(shown)
        for quoted, line in zip(shown, printed, strict=True):
            assert _same(quoted, line), f"the guide shows {quoted!r}, the snippet prints {line!r}"


def test_quoted_command_output_is_what_the_command_prints(docs_folder):
    """Each ``<!-- output-of: COMMAND -->`` block of the guide is what COMMAND prints, line
    by line (the wall time aside)."""
    blocks = _blocks((ROOT / "docs" / "guide.md").read_text(encoding="utf-8"), "output-of")
    assert blocks
    for command, quoted in blocks:
        name, *args = command.split()
        done = subprocess.run(
            [str(Path(sys.executable).with_name(name)), *args],
            capture_output=True,
            text=True,
            timeout=120,
            check=False,
            env={**os.environ, "COLUMNS": "200", "NO_COLOR": "1"},
        )
        printed = done.stdout.splitlines()
        assert len(printed) == len(quoted.splitlines()), done.stdout + done.stderr
        for shown, line in zip(quoted.splitlines(), printed, strict=True):
            assert _same(shown, line), f"the guide shows {shown!r}, {command} prints {line!r}"


def test_the_fast_extra_covers_what_the_install_page_says():
    """``docs/index.md``: the compiled engine runs every field planner, escapes included."""
    pytest.importorskip("numba")
    from swarmfield.engine.compiled.loop import unsupported
    from swarmfield.method.planners import PLANNERS, FieldPlanner
    from swarmfield.model.scenario import load_scenario

    page = (ROOT / "docs" / "index.md").read_text(encoding="utf-8")
    claim = "| `fast` | numba | the compiled engine (every field planner, escapes included) |"
    assert claim in page
    fields = [name for name, cls in PLANNERS.items() if issubclass(cls, FieldPlanner)]
    assert {"apf", "aapf", "sa-apf", "dsa-aapf"} <= set(fields)
    path = ROOT / "scenarios" / "paper-4.3-left-open.yaml"
    for name in fields:
        assert unsupported(load_scenario(path, [f"planner.name={name}"])) is None, name
