"""Exceptions raised by swarmfield, and its warnings.

Every problem a user can cause is a [`SwarmfieldError`][] whose message is one line that
names the offending field, file or option, so the command-line tool prints it as it is and
exits with status 2; so is a vehicle that does not answer or refuses ([`VehicleError`][]).
Anything else reaching the command line is a bug (status 3). A warning ([`SpeedWarning`][])
is one line too, printed as ``warning: ...`` on stderr by the command line.
"""

from __future__ import annotations

import difflib
from collections.abc import Collection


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


class VehicleError(SwarmfieldError):
    """A vehicle spoken to over MAVLink cannot be reached, breaks the mission protocol, or
    holds another mission than the one sent."""


class VehicleTimeoutError(VehicleError, TimeoutError):
    """A vehicle sent no heartbeat, or did not answer a request after the protocol's resends."""


class VehicleRefusedError(VehicleError):
    """A vehicle ended a mission transfer with a ``MISSION_ACK`` carrying an error."""


class MissionMismatchError(VehicleError):
    """The mission read back from a vehicle differs from the one sent to it."""


class SpeedWarning(UserWarning):
    """A mission asks for a speed beyond a multirotor's documented range."""


class TrackingWarning(UserWarning):
    """A vehicle model could not follow a planned path: rotors at their limits, a reference
    tilted beyond the stated bound, or control lost ([`swarmfield.flight.track`][])."""


def did_you_mean(name: object, known: Collection[str]) -> str:
    """The hint an error message about an unknown ``name`` ends with: `` (did you mean
    'x'?)`` naming the closest of ``known``, or nothing when none is close.

    Parameters
    ----------
    name
        The unknown name as given (shown as text).
    known
        The names that would have been accepted.

    Returns
    -------
    str
        The hint, with its leading space, or ``""``.
    """
    close = difflib.get_close_matches(str(name), list(known), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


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


def choice(option: str, value: str, known: Collection[str], what: str = "") -> str:
    """``value`` if it is one of ``known``, else an [`OptionError`][] naming ``option`` (and
    ``what`` the value is, e.g. "column"), with a did-you-mean hint."""
    if value not in known:
        named = f"{what} {value!r}" if what else repr(value)
        raise OptionError(
            f"{option}: unknown {named}{did_you_mean(value, known)}, expected one of {list(known)}"
        )
    return value
