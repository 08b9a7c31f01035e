"""Planners chosen by name: :data:`PLANNERS` maps a scenario's ``planner.name`` to a class.

A planner turns positions into velocities. The contract every planner keeps:

1. ``Planner(scenario, rng)`` reads its parameters from ``scenario.planner`` (the names it
   uses are listed in its ``uses``) and may draw random numbers only from ``rng``.
2. :meth:`Planner.step` is called once per Euler step, in time order, with the ``(n, d)``
   positions; it may keep state between calls (force smoothing, escapes) and returns a
   :class:`Step`.
3. :meth:`Planner.potential` gives each UAV's potential energy ``U`` at a configuration, the
   energy of the Metropolis rule (eq. 20).
4. ``events`` lists what happened during the run (dicts with at least ``kind``, ``uav``, ``t``).

:func:`swarmfield.simulate.simulate` is the only loop that calls a planner.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from swarmfield.fields import aapf, apf
from swarmfield.geometry import Contacts

if TYPE_CHECKING:
    from swarmfield.scenario import Scenario


@dataclass(frozen=True)
class Step:
    """What a planner decided at one instant; arrays are ``(n, d)`` or ``(n,)``.

    Attributes
    ----------
    u
        Velocities (eq. 1).
    force
        The force the controller acted on (``F'`` of eq. 17 for AAPF).
    goals
        Virtual targets ``X_gi`` (eq. 2).
    clearance
        Each UAV's signed distance to the nearest obstacle surface.
    in_zone
        Whether each UAV is inside some obstacle's influence radius ``rho0``.
    """

    u: np.ndarray
    force: np.ndarray
    goals: np.ndarray
    clearance: np.ndarray
    in_zone: np.ndarray


class Planner(ABC):
    """Base class; see the module docstring for the contract."""

    name: ClassVar[str]
    uses: ClassVar[tuple[str, ...]]

    def __init__(self, scenario: Scenario, rng: np.random.Generator) -> None:
        self.scenario = scenario
        self.params = scenario.planner
        self.formation = scenario.formation_model
        self.world = scenario.world
        self.gamma = scenario.gamma
        self.controller = scenario.controller
        self.rng = rng
        self.events: list[dict[str, Any]] = []

    def contacts(self, X: np.ndarray) -> Contacts:
        """UAV-obstacle pairs within ``rho0``."""
        return self.world.query(X, self.params.rho0)

    @abstractmethod
    def step(self, t: float, X: np.ndarray) -> Step:
        """Velocities at time ``t`` for positions ``X``."""

    @abstractmethod
    def potential(self, X: np.ndarray) -> np.ndarray:
        """Each UAV's potential ``U`` at positions ``X``, ``(n,)``."""


class APF(Planner):
    """Classical APF (eqs. 4-10): each UAV is pulled to its virtual target with constant gain
    ``k_att0`` and pushed by the classical repulsion; no consensus term, no smoothing, no
    adaptive gain. The scenario's controller (eq. 19) turns the force into a velocity.
    """

    name = "apf"
    uses = ("k_att0", "k_rep", "rho0", "controller")

    def step(self, t: float, X: np.ndarray) -> Step:
        p = self.params
        goals = self.formation.targets(X)
        c = self.contacts(X)
        force = apf.attraction(X, goals, p.k_att0) + apf.repulsion(c, X.shape[0], p.k_rep, p.rho0)
        in_zone = c.clearance < p.rho0
        return Step(self.controller(force, self.gamma), force, goals, c.clearance, in_zone)

    def potential(self, X: np.ndarray) -> np.ndarray:
        p = self.params
        goals = self.formation.targets(X)
        c = self.contacts(X)
        return apf.attraction_potential(X, goals, p.k_att0) + apf.repulsion_potential(
            c, X.shape[0], p.k_rep, p.rho0
        )


class AAPF(Planner):
    """Adaptive APF (section 3.2): formation attraction (eq. 13, sign corrected), goal-scaled
    repulsion (eqs. 14-16), adaptive gain (eq. 18), momentum smoothing (eq. 17), then eq. 19.
    """

    name = "aapf"
    uses = ("k_att0", "k_rep", "rho0", "alpha", "b", "rho_g", "h", "tau", "controller")

    def __init__(self, scenario: Scenario, rng: np.random.Generator) -> None:
        super().__init__(scenario, rng)
        self.h = scenario.per_uav("h")
        self.tau = scenario.per_uav("tau")
        self._smoothed: np.ndarray | None = None

    def _field(self, X: np.ndarray) -> tuple[np.ndarray, Contacts, np.ndarray, np.ndarray]:
        """Targets, contacts, zone flags and adaptive gains at ``X``."""
        p = self.params
        goals = self.formation.targets(X)
        c = self.contacts(X)
        in_zone = c.clearance < p.rho0
        rho_g = np.linalg.norm(X - goals, axis=1)
        k = aapf.adaptive_gain(in_zone, rho_g, p.k_att0, self.h, self.tau, p.rho_g)
        return goals, c, in_zone, k

    def resultant(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray, Contacts, np.ndarray]:
        """Raw resultant force ``F`` (eq. 10 with eqs. 13-16), targets, contacts, zone flags."""
        p = self.params
        goals, c, in_zone, k = self._field(X)
        f = self.formation
        force = aapf.formation_attraction(X, goals, f.offsets, f.laplacian, k) + aapf.repulsion(
            c, X, goals, p.k_rep, p.rho0, p.b
        )
        return force, goals, c, in_zone

    def step(self, t: float, X: np.ndarray) -> Step:
        force, goals, c, in_zone = self.resultant(X)
        a = self.params.alpha
        if self._smoothed is None:
            self._smoothed = force
        else:
            self._smoothed = a * self._smoothed + (1.0 - a) * force
        u = self.controller(self._smoothed, self.gamma)
        return Step(u, self._smoothed, goals, c.clearance, in_zone)

    def potential(self, X: np.ndarray) -> np.ndarray:
        p = self.params
        goals, c, _, k = self._field(X)
        f = self.formation
        return aapf.formation_potential(
            X, goals, f.offsets, f.directed_edges, k
        ) + aapf.repulsion_potential(c, X, goals, p.k_rep, p.rho0, p.b)


#: Planner classes by name; a scenario's ``planner.name`` must be a key.
PLANNERS: dict[str, type[Planner]] = {cls.name: cls for cls in (APF, AAPF)}


def make_planner(scenario: Scenario, rng: np.random.Generator) -> Planner:
    """The planner ``scenario.planner.name`` names, ready to step."""
    return PLANNERS[scenario.planner.name](scenario, rng)
