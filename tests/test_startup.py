"""The command line starts without the scientific stack: ``--help``, a command's ``--help``,
``--version`` and shell completion import none of numpy, scipy, matplotlib, pyarrow, numba or
pydantic, which only a running command needs (``benchmarks/startup.py`` measures the time)."""

from __future__ import annotations

import subprocess
import sys

import pytest

import swarmfield
from swarmfield.cli.experiments import EXPERIMENT_NAMES
from swarmfield.cli.runs import PLANNER_NAMES

HEAVY = ("numpy", "scipy", "matplotlib", "pyarrow", "numba", "pydantic")
#: The invocations that only start the command line, run in one process.
STARTS = (["--help"], ["run", "--help"], ["reproduce", "--help"], ["--version"])


def _heavy_after_start(preamble: str = "") -> list[str]:
    """The heavy modules a fresh process holds after ``preamble`` and every start in `STARTS`
    (each must exit 0), then a completion request for the command names."""
    code = (
        "import os, sys\n"
        f"{preamble}\n"
        "from swarmfield.cli import app\n"
        f"for args in [*{STARTS!r}, []]:\n"
        "    if not args:\n"
        "        os.environ.update(_SWARMFIELD_COMPLETE='complete_bash',"
        " COMP_WORDS='swarmfield ', COMP_CWORD='1')\n"
        "    try:\n"
        "        app(args, prog_name='swarmfield')\n"
        "    except SystemExit as stop:\n"
        "        assert stop.code in (0, None), (args, stop.code)\n"
        f"print(' '.join(sorted({{m.split('.')[0] for m in sys.modules}} & {set(HEAVY)!r})))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return done.stdout.splitlines()[-1].split()


def test_starting_the_command_line_imports_no_heavy_module():
    assert _heavy_after_start() == []


def test_the_start_check_can_fail():
    assert _heavy_after_start("import numpy") == ["numpy"]


def test_the_help_names_every_planner_and_experiment():
    """The help texts' names, written out so that the help needs no planner or experiment."""
    from swarmfield.method.planners import PLANNERS
    from swarmfield.studies.reproduce import EXPERIMENTS

    assert PLANNER_NAMES == tuple(PLANNERS) and EXPERIMENT_NAMES == tuple(EXPERIMENTS)


def test_the_package_imports_its_public_names_on_first_use():
    from swarmfield.engine.simulate import simulate

    assert swarmfield.simulate is simulate and set(swarmfield.__all__) <= set(dir(swarmfield))
    with pytest.raises(AttributeError, match="has no attribute 'simulat'"):
        _ = swarmfield.simulat
