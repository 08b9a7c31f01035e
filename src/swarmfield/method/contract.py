"""What every planner is: the [`Planner`][] base class and the [`Step`][] it returns.

A planner turns positions into velocities. The contract every planner keeps:

1. ``Planner(scenario, rng)`` reads its parameters from ``scenario.planner`` (the names it
   uses are listed in its ``uses``) and may draw random numbers only from ``rng``.
2. [`Planner.step`][] is called once per Euler step, in time order, with the ``(n, d)``
   positions; it may keep state between calls (force smoothing, escapes) and returns a [`Step`][].
   ``self.world`` holds the obstacles where they are at the step's time (the loop sets it before
   each call).
3. ``Planner.check(scenario)`` refuses, at validation, scenarios the planner cannot fly.
4. ``events`` lists what happened during the run (dicts with at least ``kind``, ``uav``, ``t``).

`swarmfield.method.planners.PLANNERS` names them and
[`register`][swarmfield.method.planners.register] adds one; the numpy loop
([`swarmfield.engine.loop`][]) is the only code that steps one.
"""

from __future__ import annotations

import re
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

if TYPE_CHECKING:
    from swarmfield.model.scenario import Scenario


@dataclass(frozen=True)
class Step:
    """What a planner decided at one instant; arrays are ``(n, d)`` or ``(n,)``.

    Attributes
    ----------
    u
        Velocities (eq. 1).
    force
        The force the controller acted on (``F'`` of eq. 17 for AAPF; ORCA's preferred
        velocity).
    goals
        Virtual targets ``X_gi`` (eq. 2).
    in_zone
        Whether each UAV is inside some obstacle's influence radius ``rho0``.
    """

    u: np.ndarray
    force: np.ndarray
    goals: np.ndarray
    in_zone: np.ndarray


class Planner(ABC):
    """Base class of every planner; see the module docstring for the contract."""

    name: ClassVar[str]
    uses: ClassVar[tuple[str, ...]]

    def __init__(self, scenario: Scenario, rng: np.random.Generator) -> None:
        self.scenario = scenario
        self.params = scenario.planner
        self.formation = scenario.formation_model
        self.world = scenario.world
        self.rng = rng
        self.events: list[dict[str, Any]] = []

    @classmethod
    def describe(cls) -> str:
        """The first paragraph of the class docstring as plain text (markup removed), for
        ``swarmfield planners``."""
        first = (cls.__doc__ or "").strip().split("\n\n")[0]
        first = re.sub(r"\[([^\]]*)\]\[[^\]]*\]", r"\1", first)  # [text][target] -> text
        return " ".join(first.replace("`", "").split())

    @classmethod  # noqa: B027 (no checks by default)
    def check(cls, scenario: Scenario) -> None:
        """Refuse a scenario this planner cannot fly, with a
        [`ScenarioError`][swarmfield.errors.ScenarioError] naming the field; called by
        validation."""

    @abstractmethod
    def step(self, t: float, X: np.ndarray) -> Step:
        """Velocities at time ``t`` for positions ``X``."""
