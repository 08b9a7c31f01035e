"""Command-line start-up: ``python benchmarks/startup.py [--repeats N]``.

Runs the ``swarmfield`` console script (the one beside this Python) in a fresh process for
each invocation that only starts the command line: ``--version``, ``--help``, ``COMMAND --help``
for every command and group (``bench traps`` included) and one shell-completion request (the
command names, as bash asks for them when TAB follows ``swarmfield``), and prints the median
wall time of each over ``--repeats`` rounds, then the largest, and for scale the same for the
``--help`` of a bare typer application of two commands (what typer and rich cost any command
line). The rounds interleave the invocations, so a change in the machine's speed during the run
touches all of them alike. Under ``PYTHONDONTWRITEBYTECODE=1`` every start also compiles the
swarmfield modules it imports (about 0.01 s on the 2-core development machine).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import typer.core
import typer.main

from swarmfield.cli import app

#: The installed console script, beside this Python.
SCRIPT = Path(sys.executable).parent / "swarmfield"
#: What bash's completion function sets to ask for the words that may follow ``swarmfield``.
COMPLETION = {
    "_SWARMFIELD_COMPLETE": "complete_bash",
    "COMP_WORDS": "swarmfield ",
    "COMP_CWORD": "1",
}
#: A bare typer application of two commands.
BARE = (
    "import typer\n"
    "app = typer.Typer()\n"
    "app.command('a')(lambda: None)\n"
    "app.command('b')(lambda: None)\n"
    "app()"
)


def command_paths(
    group: typer.core.TyperGroup, prefix: tuple[str, ...] = ()
) -> list[tuple[str, ...]]:
    """The name path of every command and group under ``group``, in ``--help`` order.

    Parameters
    ----------
    group
        The click group typer built for the application.
    prefix
        The names leading to ``group``.

    Returns
    -------
    list of tuple of str
        One path per command, each group before its own commands.
    """
    paths = []
    for name in group.list_commands(None):  # type: ignore[arg-type]
        sub = group.get_command(None, name)  # type: ignore[arg-type]
        paths.append((*prefix, name))
        if isinstance(sub, typer.core.TyperGroup):
            paths += command_paths(sub, (*prefix, name))
    return paths


def invocations() -> list[tuple[str, list[str], dict[str, str]]]:
    """Each start-up invocation: its label, its command line and the environment it adds.

    Returns
    -------
    list of tuple
        ``(label, argv, env)``: ``--version``, ``--help``, every command's ``--help`` and the
        completion request.
    """
    found = [(f"swarmfield {a}", [str(SCRIPT), a], {}) for a in ("--version", "--help")]
    for path in command_paths(typer.main.get_command(app)):  # type: ignore[arg-type]
        found.append((f"swarmfield {' '.join(path)} --help", [str(SCRIPT), *path, "--help"], {}))
    found.append(("swarmfield completion of 'swarmfield '", [str(SCRIPT)], COMPLETION))
    return found


def wall_time(argv: list[str], env: dict[str, str]) -> float:
    """Seconds from starting ``argv`` in a new process to its exit.

    Parameters
    ----------
    argv
        The command line.
    env
        Variables added to this process's environment.

    Returns
    -------
    float
        The wall time; an invocation that fails stops the benchmark.
    """
    start = time.perf_counter()
    subprocess.run(
        argv,
        env={**os.environ, **env},
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        check=True,
    )
    return time.perf_counter() - start


def main() -> None:
    """Measure every invocation and print the medians."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7, help="rounds of every invocation")
    repeats = parser.parse_args().repeats
    bare = ("a bare typer application's --help", [sys.executable, "-c", BARE, "--help"], {})
    runs = [*invocations(), bare]
    times: dict[str, list[float]] = {label: [] for label, _, _ in runs}
    for _ in range(repeats):
        for label, argv, env in runs:
            times[label].append(wall_time(argv, env))
    medians = {label: statistics.median(t) for label, t in times.items()}
    scale = medians.pop(bare[0])
    print(f"swarmfield start-up, median wall time of {repeats} fresh processes each:")
    for label, median in medians.items():
        print(f"  {median:6.3f} s  {label}")
    worst = max(medians, key=medians.__getitem__)
    print(f"largest: {medians[worst]:.3f} s ({worst})")
    print(f"for scale, {bare[0]}: {scale:.3f} s")


if __name__ == "__main__":
    main()
