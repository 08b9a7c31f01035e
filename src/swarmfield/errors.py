"""Exceptions raised by swarmfield.

Every problem a user can cause is a :class:`SwarmfieldError` whose message is one line that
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
    """A scenario (file, dictionary or override) is invalid.

    Parameters
    ----------
    message
        One line: ``"<field.path>: <problem>"``.
    """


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
