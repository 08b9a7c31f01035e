"""The ``swarmfield`` command: one module per group of commands, on the group of
[`swarmfield.cli.app`][], which holds the one error path and the shared options. The modules
are imported in the order ``--help`` lists their commands. Each command imports what it needs
(numpy, pydantic, the engine, the studies) when it runs, so that ``--help``, ``--version`` and
shell completion load typer and rich only (``tests/test_startup.py``).

Exit codes: 0 the goal was reached (for ``reproduce``: every run of the paper's method reached
it; baselines trapped by design do not count against it), 1 a run ended otherwise, 2 a user
mistake (one line on stderr naming the field, file or option and the problem, found before any
simulation starts where it can be), 3 an internal error (one line; ``--debug`` or
``SWARMFIELD_DEBUG=1`` shows the traceback), 130 interrupted (Ctrl-C).
"""

# isort: off
from swarmfield.cli import runs
from swarmfield.cli import experiments
from swarmfield.cli import studies
from swarmfield.cli import flight
from swarmfield.cli.app import app, main

# isort: on

__all__ = ["app", "experiments", "flight", "main", "runs", "studies"]
