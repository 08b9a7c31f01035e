"""What every planner is: the [`Planner`][] base class and the [`Step`][] it returns.

A planner turns positions into velocities. The contract every planner keeps:

1. ``Planner(scenario, rng)`` reads its parameters from ``scenario.planner`` (the names it
   uses are listed in its ``uses``) and may draw random numbers only from ``rng``.
2. [`Planner.step`][] is called once per Euler step, in time order, with the ``(n, d)``
   positions; it may keep state between calls (force smoothing, escapes) and returns a [`Step`][].
   ``self.world`` holds the obstacles where they are at the step's time (the loop sets it before
   each call). A planner that calls [`Planner.steer`][] first flies ``planner.guidance``:
   ``self.goal`` and ``self.offsets`` are then the step's leader target and offsets
   ([`swarmfield.method.guidance`][]), else the formation's.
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

from swarmfield.method.guidance import Guide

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
        self.guide = None if scenario.planner.guidance is None else Guide(scenario)
        self.goal, self.offsets = self.formation.goal, self.formation.offsets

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

    def steer(self, t: float, X: np.ndarray) -> None:
        """The step's leader target and offsets into ``self.goal`` and ``self.offsets``: the
        guide's with ``planner.guidance``, else the formation's."""
        if self.guide is not None:
            k = round(t / self.scenario.sim.dt)
            self.goal, self.offsets = self.guide.update(k, t, self.world, X)

    @property
    def guided(self) -> bool:
        """Whether the step follows a route (guidance is on and has one): the annealing
        escape then rests, the route being the way out."""
        return self.guide is not None and self.guide.route is not None

    def slots(self, X: np.ndarray) -> np.ndarray:
        """The virtual targets (eq. 2) of the step: the leader's target, else ``X_1 - D_i``
        with the step's offsets."""
        return self.formation.targets(X, self.goal, self.offsets)
