"""The command group: its options, the one error path of every command (one line and an
exit code for each kind of failure, [`swarmfield.cli`][]), and the helpers the commands share.
"""

from __future__ import annotations

import errno
import functools
import os
import shutil
import sys
from collections.abc import Callable, Collection
from pathlib import Path
from typing import Annotated, Any, TypeVar

import typer
import typer.core
from rich.console import Console
from rich.markup import escape
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    ProgressColumn,
    Task,
    TaskProgressColumn,
    TextColumn,
    TimeRemainingColumn,
)
from rich.table import Table
from rich.text import Text
from typer._click.exceptions import ClickException, NoArgsIsHelpError  # typer's own click

from swarmfield.errors import OptionError, SwarmfieldError

#: What Ctrl-C prints outside a batch (a batch says what it kept).
INTERRUPTED = "interrupted: nothing was written"


class _OneLineErrors(typer.core.TyperGroup):
    """The command group: a usage error (unknown option, value out of range, missing
    argument) is one ``error:`` line and exit 2, like every other user mistake."""

    def main(self, *args: Any, standalone_mode: bool = True, **kwargs: Any) -> Any:
        if not standalone_mode:
            return super().main(*args, standalone_mode=False, **kwargs)
        try:
            code = super().main(*args, standalone_mode=False, **kwargs)
        except NoArgsIsHelpError as err:
            err.show()
            sys.exit(2)
        except ClickException as err:
            where = f" (see '{err.ctx.command_path} --help')" if getattr(err, "ctx", None) else ""
            message = " ".join(err.format_message().split())
            typer.echo(f"error: {message}{where}", err=True)
            sys.exit(err.exit_code)
        except typer.Abort:
            typer.echo(INTERRUPTED, err=True)
            sys.exit(130)
        sys.exit(code if isinstance(code, int) else 0)


_shown_type = typer.core.TyperOption.display_type_rich


def _flag_type(self: typer.core.TyperOption, ctx: Any) -> str | None:
    """A flag takes no value, so its help shows no type (typer shows ``<bool>``)."""
    return None if self.is_flag else _shown_type(self, ctx)


typer.core.TyperOption.display_type_rich = _flag_type  # type: ignore[method-assign]
_typer_process_value = typer.core.TyperOption.process_value


def _unset_flag(self: typer.core.TyperOption, ctx: Any, value: Any) -> Any:
    """A flag not given (``None``: the group's ``--help`` and ``--show-completion`` when a
    command is named) stays ``None``, as typer's coercion leaves it, without building that
    coercion first (it imports pydantic, which no command's help needs)."""
    if value is None and self.is_flag and not (self.multiple or self.required):
        return value if self.callback is None else self.callback(ctx, self, value)
    return _typer_process_value(self, ctx, value)


typer.core.TyperOption.process_value = _unset_flag  # type: ignore[method-assign]

app = typer.Typer(
    cls=_OneLineErrors,
    no_args_is_help=True,
    pretty_exceptions_show_locals=False,
    help="Multi-UAV formation flight with artificial potential fields (DSA-AAPF).",
)
#: Environment variable that, set to 1, lets an internal error's traceback through.
DEBUG_ENV = "SWARMFIELD_DEBUG"
_state = {"debug": False}
#: Errors of the terminal or pipe the command prints to (not bugs, not the user's input).
_OUTPUT_ERRNOS = (errno.ENOSPC, errno.EIO, errno.EDQUOT)
Command = TypeVar("Command", bound=Callable[..., Any])


def _show_version(value: bool) -> None:
    if value:
        from swarmfield import __version__

        typer.echo(f"swarmfield {__version__}")
        raise typer.Exit()


@app.callback()
def _options(
    debug: Annotated[
        bool, typer.Option("--debug", help=f"Show internal errors' tracebacks ({DEBUG_ENV}=1).")
    ] = False,
    version: Annotated[
        bool,
        typer.Option(
            "--version", callback=_show_version, is_eager=True, help="Print the version and exit."
        ),
    ] = False,
) -> None:
    """Multi-UAV formation flight with artificial potential fields (DSA-AAPF)."""
    _state["debug"] = debug or os.environ.get(DEBUG_ENV, "") == "1"


def _guarded(command: Command) -> Command:
    """The one error path of every command: a [`SwarmfieldError`][] is one line and exit 2,
    Ctrl-C one line and exit 130, anything else one line saying it is a bug and exit 3."""

    @functools.wraps(command)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return command(*args, **kwargs)
        except (typer.Exit, typer.Abort, ClickException):
            raise
        except SwarmfieldError as err:
            typer.echo(f"error: {err}", err=True)
            raise typer.Exit(2) from None
        except KeyboardInterrupt:
            typer.echo(INTERRUPTED, err=True)
            raise typer.Exit(130) from None
        except BrokenPipeError:
            _reader_gone()
        except Exception as err:
            if isinstance(err, OSError) and err.errno in _OUTPUT_ERRNOS:
                typer.echo(f"error: cannot write the output ({err.strerror})", err=True)
                raise typer.Exit(2) from None
            if _state["debug"]:
                raise
            text = " ".join(str(err).split())[:200]
            typer.echo(
                f"internal error (a bug in swarmfield): {type(err).__name__}: {text}; rerun with "
                f"--debug (or {DEBUG_ENV}=1) for the traceback and report it",
                err=True,
            )
            raise typer.Exit(3) from None

    return wrapper  # type: ignore[return-value]


def command(*names: str, group: typer.Typer = app) -> Callable[[Command], Command]:
    """Register a guarded command."""

    def register(command: Command) -> Command:
        return group.command(*names)(_guarded(command))

    return register


def _reader_gone() -> None:
    """The reader of standard output went away (``swarmfield planners | head -1``): stop
    quietly with 141, the shell's code for SIGPIPE (1 would mean a run missed its goal)."""
    os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    raise SystemExit(141)


class _Console(Console):
    def on_broken_pipe(self) -> None:
        _reader_gone()


#: Tables are wider than 80 columns; keep them whole (180 columns) when the output is a pipe.
console = _Console(highlight=False, width=max(180, shutil.get_terminal_size().columns))

ScenarioArg = Annotated[Path, typer.Argument(help="Scenario YAML file.", show_default=False)]
RunDirArg = Annotated[Path, typer.Argument(help="A run folder written by run --out.")]
SetOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--set",
        metavar="KEY.PATH=VALUE",
        help="Override a scenario value, key.path=value (YAML scalar or list). Repeatable.",
        show_default=False,
    ),
]
QuietOpt = Annotated[bool, typer.Option("--quiet", "-q", help="Print only errors.")]
ForceOpt = Annotated[
    bool, typer.Option("--force", "-f", help="Replace an earlier result at --out (wholly).")
]


class _RateColumn(ProgressColumn):
    """Runs per second."""

    def render(self, task: Task) -> Text:
        return Text("" if task.speed is None else f"{task.speed:.2f} runs/s")


def progress_bar(label: str, quiet: bool, runs: bool = True) -> Progress:
    """A progress bar (runs done, rate, time left; or simulated time for one run), silent with
    --quiet or off a terminal."""
    counts = (MofNCompleteColumn(), _RateColumn()) if runs else (TaskProgressColumn(),)
    return Progress(
        TextColumn(label),
        BarColumn(),
        *counts,
        TimeRemainingColumn(),
        console=console,
        disable=quiet or not console.is_terminal,
    )


def vec(values: list[float], digits: int = 5) -> str:
    return "(" + ", ".join(f"{v:.{digits}f}" for v in values) + ")"


def names_option(option: str, value: str, known: Collection[str]) -> list[str]:
    """The comma-separated names of ``option``, each one of ``known``."""
    names = [p.strip() for p in value.split(",") if p.strip()]
    unknown = [p for p in names if p not in known]
    if unknown or not names:
        raise OptionError(
            f"{option}: unknown {unknown or 'empty list'}, expected names from {list(known)}"
        )
    return names


def runs_table(title: str, summary: list[dict[str, Any]], by: tuple[str, ...]) -> Table:
    """The per-group figures of [`swarmfield.studies.rows.bench_table`][] as a rich table."""
    table = Table(title=title)
    for col in (
        *by,
        "reached",
        "collisions",
        "UAV collisions",
        "t_end (s)",
        "leader path",
        "leader path ratio",
        "worst UAV's ratio",
    ):
        table.add_column(col, justify="left" if col in by else "right", no_wrap=True)

    def fmt(*values: float | None) -> str:
        return " / ".join("-" if v is None else f"{v:.3g}" for v in values)

    for t in summary:
        refused = f", {t['refused']} refused" if t["refused"] else ""
        table.add_row(
            *(escape(str(t[c])) for c in by),
            f"{t['reached']}/{t['runs']} ({100 * t['success_rate']:.1f} %){refused}",
            str(t["collisions"]),
            str(t["uav_collisions"]),
            fmt(t["t_end_median"], t["t_end_p90"]),
            fmt(t["path_median"], t["path_p90"]),
            fmt(t["ratio_median"], t["ratio_p90"]),
            fmt(t["worst_ratio_median"]),
        )
    return table


def main() -> None:
    """Console-script entry point."""
    app()
