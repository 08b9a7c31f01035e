"""Exceptions raised by swarmfield.

Every problem with user input is a :class:`ScenarioError` whose message is one line that names
the offending field, so the command-line tool can print it as it is and exit with status 2.
"""

from __future__ import annotations


class SwarmfieldError(Exception):
    """Base class of every error swarmfield raises on purpose."""


class ScenarioError(SwarmfieldError, ValueError):
    """A scenario (file, dictionary or override) is invalid.

    Parameters
    ----------
    message
        One line: ``"<field.path>: <problem>"``.
    """
