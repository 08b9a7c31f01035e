"""Planners chosen by name: `PLANNERS` maps a scenario's ``planner.name`` to a class.

Every planner keeps the contract of [`swarmfield.method.contract`][]. The potential-field planners
([`FieldPlanner`][]) also give:

1. [`FieldPlanner.potential`][]: each UAV's potential energy ``U`` at a configuration, the
   energy of the Metropolis rule (eq. 20).
2. [`FieldPlanner.own_field`][]: the field a UAV would feel alone (its own target and the
   obstacles, no consensus), at any points, for look-ahead.

[`ORCA`][swarmfield.method.orca.ORCA] is the peer: velocities from the RVO2 library, no field.
"""

from __future__ import annotations

from abc import abstractmethod
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from swarmfield.method.contract import Planner, Step
from swarmfield.method.control import Controller
from swarmfield.method.escape import Escape
from swarmfield.method.fields import aapf, apf, separation
from swarmfield.method.orca import ORCA
from swarmfield.model import registry
from swarmfield.model.geometry import Contacts

if TYPE_CHECKING:
    from swarmfield.model.scenario import Scenario


@dataclass(frozen=True)
class Field:
    """A potential field evaluated at one configuration; arrays ``(n, d)`` or ``(n,)``.

    Attributes
    ----------
    goals
        Virtual targets ``X_gi``.
    contacts
        Repulsion elements within ``rho0``.
    in_zone
        Inside some obstacle's influence radius.
    attraction, repulsion
        The raw attractive and repulsive forces; their sum is the resultant (eq. 10).
    """

    goals: np.ndarray
    contacts: Contacts
    in_zone: np.ndarray
    attraction: np.ndarray
    repulsion: np.ndarray


class FieldPlanner(Planner):
    """Base class of the potential-field planners.

    Subclasses define the field ([`evaluate`][], [`potential`][]) and may smooth the
    resultant ([`smooth`][]); setting ``deflected`` to ``True`` or ``False`` adds the
    deflected or plain annealing escape of [`swarmfield.method.escape`][].
    """

    deflected: ClassVar[bool | None] = None

    def __init__(self, scenario: Scenario, rng: np.random.Generator) -> None:
        super().__init__(scenario, rng)
        self.gamma = scenario.gamma
        self.controller = Controller.of(scenario.planner.controller)
        self.v_max, self.a_max = scenario.limit("v_max"), scenario.limit("a_max")
        self.escape = (
            None
            if self.deflected is None
            else Escape(self, scenario.planner.escape, deflected=self.deflected)
        )

    def targets(self, X: np.ndarray) -> np.ndarray:
        """Virtual targets (eq. 2), with the escape's trail points for followers whose slot is
        hidden (``planner.escape.follow: trail``)."""
        goals = self.slots(X)
        return goals if self.escape is None else self.escape.targets(goals)

    def contacts(self, X: np.ndarray) -> Contacts:
        """Repulsion elements within ``rho0``."""
        return self.world.query(X, self.params.rho0)

    @abstractmethod
    def evaluate(self, X: np.ndarray) -> Field:
        """The field at positions ``X``."""

    @abstractmethod
    def potential(self, X: np.ndarray, part: str = "total") -> np.ndarray:
        """Each UAV's potential ``U`` at positions ``X``, ``(n,)``: ``part="total"`` or only
        the ``"repulsive"`` part."""

    @abstractmethod
    def own_field(
        self, P: np.ndarray, goals: np.ndarray, uavs: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The field each of the UAVs ``uavs`` would feel alone at the points ``P`` with fixed
        targets ``goals``: attraction to its target and repulsion, without the consensus
        term; and whether each point is in an influence zone. Rows are independent, so a
        look-ahead can probe several points at once."""

    def smooth(self, force: np.ndarray) -> np.ndarray:
        """The force the controller acts on; the raw resultant unless a subclass smooths it."""
        return force

    def restart_smoothing(self, uavs: np.ndarray) -> None:
        """Forget the smoothing memory of these UAVs (after an escape); none without smoothing."""

    def step(self, t: float, X: np.ndarray) -> Step:
        """Velocities at time ``t`` for positions ``X``, with the obstacles where they are at
        ``t``; with ``planner.separation`` the UAV-UAV repulsion joins the resultant before
        smoothing; with ``planner.guidance`` the targets are the guide's, and with the safety
        filter too the repulsion is left out where no obstacle moves (see
        [`swarmfield.method.guidance`][])."""
        self.steer(t, X)
        field = self.evaluate(X)
        if self.guided and self.params.safety is not None and not self.scenario.world.moving:
            resultant = field.attraction.copy()
        else:
            resultant = field.attraction + field.repulsion
        sep = self.params.separation
        others = None
        if sep is not None:
            others = separation.separation(X, self.scenario.radius, sep.radius, sep.gain)
            resultant = resultant + others
        force = self.smooth(resultant)
        if self.controller.mode == "cruise":
            rho = np.linalg.norm(X - field.goals, axis=1)
            u = self.controller.cruise(force, rho, self.v_max, self.a_max)
            rigid = (self.offsets == self.formation.offsets).all(axis=1)
            u = self.controller.carried(u, rho, self.v_max, self.a_max, rigid)
        else:
            u = self.controller(force, self.gamma)
        if self.escape is not None and not self.guided:
            u = self.escape.update(t, X, field, u, others)
        return Step(u, force, field.goals, field.in_zone)


class APF(FieldPlanner):
    """Classical APF (eqs. 4-10): each UAV is pulled to its virtual target with constant gain
    ``k_att0`` and pushed by the classical repulsion; no consensus term, no smoothing, no
    adaptive gain. The scenario's controller (eq. 19) turns the force into a velocity.
    """

    name = "apf"
    uses = ("k_att0", "k_rep", "rho0", "polygon_field", "controller", "separation")

    def evaluate(self, X: np.ndarray) -> Field:
        p = self.params
        goals = self.targets(X)
        c = self.contacts(X)
        return Field(
            goals,
            c,
            c.clearance < p.rho0,
            apf.attraction(X, goals, p.k_att0),
            apf.repulsion(c, X.shape[0], p.k_rep, p.rho0),
        )

    def own_field(
        self, P: np.ndarray, goals: np.ndarray, uavs: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        p = self.params
        c = self.contacts(P)
        rep = apf.repulsion(c, P.shape[0], p.k_rep, p.rho0)
        return apf.attraction(P, goals, p.k_att0), rep, c.clearance < p.rho0

    def potential(self, X: np.ndarray, part: str = "total") -> np.ndarray:
        p = self.params
        goals = self.targets(X)
        rep = apf.repulsion_potential(self.contacts(X), X.shape[0], p.k_rep, p.rho0)
        if part == "repulsive":
            return rep
        return apf.attraction_potential(X, goals, p.k_att0) + rep


class AAPF(FieldPlanner):
    """Adaptive APF (section 3.2): formation attraction (eq. 13, sign corrected), goal-scaled
    repulsion (eqs. 14-16), adaptive gain (eq. 18), momentum smoothing (eq. 17), then eq. 19.
    """

    name = "aapf"
    uses = (
        "k_att0",
        "k_rep",
        "rho0",
        "alpha",
        "b",
        "rho_g",
        "h",
        "tau",
        "adaptive_gain",
        "polygon_field",
        "controller",
        "separation",
    )

    def __init__(self, scenario: Scenario, rng: np.random.Generator) -> None:
        super().__init__(scenario, rng)
        self.h = scenario.per_uav("h")
        self.tau = scenario.per_uav("tau")
        self._smoothed: np.ndarray | None = None
        self._restart = np.zeros(scenario.n, dtype=bool)

    @property
    def consensus_gain(self) -> float | None:
        """Gain of eq. 13's consensus term: ``k_att0`` when eq. 18's gain scales the goal term
        only (``adaptive_gain: goal``), ``None`` (the adaptive gain) for ``both``."""
        return self.params.k_att0 if self.params.adaptive_gain == "goal" else None

    def _gains(
        self, X: np.ndarray, goals: np.ndarray | None = None, uavs: np.ndarray | slice = slice(None)
    ) -> tuple[np.ndarray, Contacts, np.ndarray, np.ndarray]:
        """Targets (the formation's unless given), contacts, zone flags and adaptive gains
        (eq. 18) at ``X``, for the UAVs ``uavs`` (all by default)."""
        p = self.params
        goals = self.targets(X) if goals is None else goals
        c = self.contacts(X)
        in_zone = c.clearance < p.rho0
        rho_g = np.linalg.norm(X - goals, axis=1)
        k = aapf.adaptive_gain(in_zone, rho_g, p.k_att0, self.h[uavs], self.tau[uavs], p.rho_g)
        return goals, c, in_zone, k

    def evaluate(self, X: np.ndarray) -> Field:
        p = self.params
        goals, c, in_zone, k = self._gains(X)
        f = self.formation
        cut = None if self.escape is None else self.escape.suspended(X)
        lap = f.laplacian if cut is None else f.laplacian_without(cut)
        return Field(
            goals,
            c,
            in_zone,
            aapf.formation_attraction(X, goals, self.offsets, lap, k, self.consensus_gain),
            aapf.repulsion(c, X, goals, p.k_rep, p.rho0, p.b),
        )

    def own_field(
        self, P: np.ndarray, goals: np.ndarray, uavs: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        p = self.params
        _, c, in_zone, k = self._gains(P, goals, uavs)
        rep = aapf.repulsion(c, P, goals, p.k_rep, p.rho0, p.b)
        return -k[:, None] * (P - goals), rep, in_zone

    def smooth(self, force: np.ndarray) -> np.ndarray:
        """Eq. 17: ``F' = alpha F'_prev + (1 - alpha) F``, starting from ``F'(0) = F(0)``."""
        a = self.params.alpha
        if self._smoothed is None:
            self._smoothed = force
        else:
            self._smoothed = a * self._smoothed + (1.0 - a) * force
            self._smoothed[self._restart] = force[self._restart]
            self._restart[:] = False
        return self._smoothed

    def restart_smoothing(self, uavs: np.ndarray) -> None:
        self._restart[uavs] = True

    def potential(self, X: np.ndarray, part: str = "total") -> np.ndarray:
        p = self.params
        goals, c, _, k = self._gains(X)
        rep = aapf.repulsion_potential(c, X, goals, p.k_rep, p.rho0, p.b)
        if part == "repulsive":
            return rep
        f = self.formation
        edges = f.directed_edges
        return aapf.formation_potential(X, goals, self.offsets, edges, k, self.consensus_gain) + rep


ESCAPE_USES = ("escape",)


class SAAPF(APF):
    """SA-APF, the common baseline: classical APF plus plain simulated annealing from local
    minima (random candidates, Metropolis rule eq. 20, cooling eq. 21)."""

    name = "sa-apf"
    uses = APF.uses + ESCAPE_USES
    deflected = False


class DSAAAPF(AAPF):
    """DSA-AAPF, the paper's method: AAPF plus the deflected annealing escape (eqs. 20-23)."""

    name = "dsa-aapf"
    uses = AAPF.uses + ESCAPE_USES
    deflected = True


#: Planner classes by name; a scenario's ``planner.name`` must be a key.
PLANNERS: dict[str, type[Planner]] = {}


def register(planner: type[Planner]) -> type[Planner]:
    """Make ``planner`` the one a scenario's ``planner.name: <planner.name>`` flies: add it to
    `PLANNERS` and its check to validation ([`swarmfield.model.registry`][]). Returns
    the class, so it works as a class decorator; a name already taken is refused."""
    if planner.name in PLANNERS:
        raise ValueError(f"planner name {planner.name!r} is taken by {PLANNERS[planner.name]}")
    PLANNERS[planner.name] = planner
    registry.register_planner(planner.name, planner)
    return planner


for _planner in (APF, AAPF, SAAPF, DSAAAPF, ORCA):
    register(_planner)


def make_planner(scenario: Scenario, rng: np.random.Generator) -> Planner:
    """The planner ``scenario.planner.name`` names, ready to step."""
    return PLANNERS[scenario.planner.name](scenario, rng)
