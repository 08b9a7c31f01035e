"""ORCA, the peer planner: velocities from the RVO2 library through the ``pyrvo`` package.

Optimal Reciprocal Collision Avoidance (van den Berg et al., 2011) is what a swarm engineer
would use instead of potential fields. Each step every UAV asks RVO2 for the velocity closest to
its preferred one that avoids the others and the obstacles for ``planner.orca.time_horizon``
seconds. The preferred velocity points to the UAV's formation slot, the same virtual target
``X_gi`` (eq. 2) the field planners use, at ``distance / approach_time``, capped by
``uavs.v_max`` (ORCA's speed bound, so required). Agents have the bodies of ``uavs.radius``.

Obstacles that do not move are RVO2 polygons (a circle as the circumscribed regular 32-gon of
[`outlines`][swarmfield.model.geometry.Circles.outlines], counter-clockwise as RVO2 requires).
RVO2's obstacles cannot move, so a moving circle is an RVO2 agent placed and given its velocity
every step; ORCA then expects it to take half of every avoidance, which it does not, so ORCA
under-reacts to it by design. Moving boxes and polygons are refused. 2D only (RVO2 is 2D).

The loop of [`swarmfield.engine.simulate.simulate`][] integrates the positions as for every other
planner: RVO2 is told each step where the UAVs are and how fast they flew the last step, and
only its new velocities are used. ``planner.separation`` and the escape do not apply.
"""

from __future__ import annotations

from types import ModuleType
from typing import TYPE_CHECKING

import numpy as np
from shapely.geometry.polygon import orient

from swarmfield.errors import ScenarioError, missing_extra
from swarmfield.method.contract import Planner, Step
from swarmfield.model.geometry import Circles, World
from swarmfield.model.sections import CircleSpec
from swarmfield.model.vehicle import limit_norm

if TYPE_CHECKING:
    from swarmfield.model.scenario import Scenario


def _pyrvo() -> ModuleType:
    try:
        import pyrvo
    except ImportError:
        raise missing_extra("planner orca needs the pyrvo package (RVO2)", "peers") from None
    return pyrvo


def _moving_circles(world: World, which: np.ndarray) -> np.ndarray:
    """``(k, 2)`` centres of the circles numbered ``which`` in ``world``."""
    out = np.zeros((which.size, 2))
    for shape, offset in zip(world.shapes, world.offsets, strict=False):
        mine = (which >= offset) & (which < offset + shape.count)
        if mine.any():
            assert isinstance(shape, Circles)
            out[mine] = shape.centers[which[mine] - offset]
    return out


class ORCA(Planner):
    """ORCA, the peer (the RVO2 library, pyrvo): each UAV flies the velocity nearest its
    preferred one, toward its formation slot, that avoids the other UAVs and the obstacles."""

    name = "orca"
    uses = ("orca", "rho0")

    @classmethod
    def check(cls, scenario: Scenario) -> None:
        if scenario.dim != 2:
            raise ScenarioError(
                f"planner.name: orca is 2D only (RVO2 is a 2D library); this scenario is "
                f"{scenario.dim}D"
            )
        if scenario.uavs.v_max is None:
            raise ScenarioError("uavs.v_max: planner orca needs a speed bound; set uavs.v_max")
        if not (scenario.radius > 0).all():
            raise ScenarioError(
                "uavs.radius: planner orca needs bodies (radius above 0): RVO2 lets a point "
                "graze its obstacles, and a step can take it inside"
            )
        for k, spec in enumerate(scenario.obstacles):
            if spec.motion is not None and not isinstance(spec.shape, CircleSpec):
                raise ScenarioError(
                    f"obstacles[{k}].motion: planner orca moves circles only (RVO2's obstacles "
                    "are static; a moving circle becomes an agent)"
                )

    def __init__(self, scenario: Scenario, rng: np.random.Generator) -> None:
        super().__init__(scenario, rng)
        rvo = _pyrvo()
        o = self.params.orca
        self.v_max = scenario.limit("v_max")
        assert self.v_max is not None  # check() refused the scenario otherwise
        self.dt = scenario.sim.dt
        self.approach_time = o.approach_time
        self.moving = np.flatnonzero([s.motion is not None for s in scenario.obstacles])
        radius = scenario.radius
        neighbour_dist = o.neighbor_dist
        if neighbour_dist is None:
            neighbour_dist = float(self.v_max.max() * o.time_horizon + 2 * radius.max())
        self.sim = rvo.RVOSimulator()
        self.sim.set_time_step(self.dt)
        self.sim.set_agent_defaults(
            neighbour_dist,
            o.max_neighbors,
            o.time_horizon,
            o.obstacle_time_horizon,
            float(radius.max()),
            float(self.v_max.max()),
        )
        for i, p in enumerate(scenario.start):
            self.sim.add_agent(tuple(p))
            self.sim.set_agent_radius(i, float(radius[i]))
            self.sim.set_agent_max_speed(i, float(self.v_max[i]))
        self._obstacle_agents = []
        for j, c in zip(self.moving, _moving_circles(scenario.world, self.moving), strict=True):
            agent = self.sim.add_agent(tuple(c))
            self.sim.set_agent_radius(agent, float(scenario.obstacles[j].shape.radius))
            self.sim.set_agent_max_speed(agent, 1e9)
            self._obstacle_agents.append(agent)
        for shape in scenario.static_world.shapes:
            for outline in shape.outlines(0.0):
                ring = np.asarray(orient(outline, 1.0).exterior.coords)[:-1]
                self.sim.add_obstacle([tuple(v) for v in ring])
        self.sim.process_obstacles()
        self._previous: np.ndarray | None = None

    def step(self, t: float, X: np.ndarray) -> Step:
        """RVO2's velocities at ``t``; ``force`` in the [`Step`][] is the preferred velocity."""
        self.steer(t, X)
        goals = self.slots(X)
        preferred = limit_norm((goals - X) / self.approach_time, self.v_max)
        flown = np.zeros_like(X) if self._previous is None else (X - self._previous) / self.dt
        self._previous = X.copy()
        sim = self.sim
        for i in range(X.shape[0]):
            sim.set_agent_position(i, tuple(X[i]))
            sim.set_agent_velocity(i, tuple(flown[i]))
            sim.set_agent_pref_velocity(i, tuple(preferred[i]))
        motion = self.scenario.world.motion
        if motion is not None and self.moving.size:
            here = _moving_circles(self.world, self.moving)
            shift = motion.displacement(t + self.dt) - motion.displacement(t)
            velocity = shift[self.moving] / self.dt
            for agent, p, v in zip(self._obstacle_agents, here, velocity, strict=True):
                sim.set_agent_position(agent, tuple(p))
                sim.set_agent_velocity(agent, tuple(v))
                sim.set_agent_pref_velocity(agent, tuple(v))
        sim.do_step()
        u = np.array([sim.get_agent_velocity(i).to_tuple() for i in range(X.shape[0])])
        return Step(u, preferred, goals, self.world.clearance(X) < self.params.rho0)
