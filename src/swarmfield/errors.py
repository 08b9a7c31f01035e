"""Exceptions raised by swarmfield.

Every problem a user can cause is a [`SwarmfieldError`][] whose message is one line that
names the offending field, file or option, so the command-line tool prints it as it is and
exits with status 2. Anything else reaching the command line is a bug (status 3).
"""

from __future__ import annotations


class SwarmfieldError(Exception):
    """Base class of every error swarmfield raises on purpose.

    Its text is always one printable line: control characters that came in with user input
    (a newline in a key, an escape sequence in a file name) are shown escaped.
    """

    def __str__(self) -> str:
        text = super().__str__()
        return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


class ScenarioError(SwarmfieldError, ValueError):
    """A scenario (file, dictionary or override) is invalid; the message is one line,
    ``"<field.path>: <problem>"``."""


class OptionError(SwarmfieldError, ValueError):
    """A command or function argument is out of range or inconsistent with the input."""


class RunFolderError(SwarmfieldError):
    """A run folder given to be read is missing, damaged or inconsistent."""


class OutputError(SwarmfieldError):
    """An output location cannot be written, or holds something that must not be replaced."""


class MissingExtraError(SwarmfieldError, ImportError):
    """An optional package the request needs is not installed; the message names the extra."""


class SweepError(SwarmfieldError, ValueError):
    """A sweep file is invalid, or a sweep folder does not match the sweep asked for."""


def install_command(extra: str) -> str:
    """The command that adds the optional dependencies ``extra`` to *this* installation:
    ``pip install -e '/path/to/clone[extra]'`` for an editable install from a clone (read
    from the distribution's ``direct_url.json``, PEP 610), the folder for an install from a
    folder, else the package index's ``pip install 'swarmfield[extra]'``."""
    import json
    from importlib.metadata import PackageNotFoundError, distribution
    from urllib.parse import unquote, urlparse

    try:
        raw = distribution("swarmfield").read_text("direct_url.json")
        origin = json.loads(raw) if raw else {}
    except (PackageNotFoundError, ValueError):
        origin = {}
    url = urlparse(str(origin.get("url", "")))
    if url.scheme == "file" and "dir_info" in origin:
        editable = " -e" if origin["dir_info"].get("editable") else ""
        return f"pip install{editable} '{unquote(url.path)}[{extra}]'"
    return f"pip install 'swarmfield[{extra}]'"


def missing_extra(what: str, extra: str) -> MissingExtraError:
    """The [`MissingExtraError`][] for ``what`` (e.g. "planner orca needs the pyrvo
    package"), ending with the install command that fits this installation."""
    return MissingExtraError(f"{what}: {install_command(extra)}")
