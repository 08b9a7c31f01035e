"""The safety filter under every planner: the velocity nearest the planner's that keeps every
body clear of every obstacle and of every other body (control barrier functions; not in the
paper).

Each step each UAV ``i`` solves its own small quadratic programme over the barriers within
reach, decentralized as in Wang, Ames & Egerstedt, "Safety barrier certificates for
collision-free multirobot systems" (IEEE T-RO 2017), whose centralized form is the Robotarium
simulator's barrier certificates:

    minimize |u_i - u0_i|^2   subject to   a_k . u_i <= b_k  (every barrier k of UAV i),
                                           |u_i| <= v_max_i  (with uavs.v_max).

The barriers, with body radii ``r``, ``margin`` the safety distance and ``gamma`` the rate:

* an obstacle element (a circle, sphere or box; a polygon's edge) at signed distance ``rho``
  with outward normal ``n``, moving at ``v_o`` over the step: ``h = rho - r_i - margin`` and
  ``dh/dt = n . (u_i - v_o) >= -beta(h)``, the half-space of its nearest point;
* two UAVs: ``h_ij = |x_i - x_j|^2 - D_ij^2`` with ``D_ij = r_i + r_j + margin``, the pair
  constraint ``-2 (x_i - x_j) . (u_i - u_j) <= beta_ij``. Each UAV takes half of what the
  pair may still close beyond what it closes at the present velocities ``V``:
  ``-2 (x_i - x_j) . (u_i - V_i) <= (beta_ij - c_ij) / 2`` with
  ``c_ij = -2 (x_i - x_j) . (V_i - V_j)``, and the mirror for ``j``; the two halves add up to
  the pair's constraint, and two UAVs flying together are not slowed by it.

``beta`` is ``gamma h``. With ``uavs.a_max`` the velocity cannot change at once: the
programme's variable is then the velocity flown next, within ``a_max dt`` of the present one
(the speed bound applied after, as the vehicle applies it), and the rate is also capped by a
braking margin, the approach speed from which the body can still stop within the gap
decelerating at ``brake * a_max`` (``sqrt(2 brake a_max h)`` for an obstacle, the same on the
pair's distance with both UAVs braking), so the barriers never ask for more than the vehicle
can give. With ``gamma dt <= 1`` (validation checks it) an Euler step keeps a non-negative barrier
non-negative: exactly for a half-space, and for a pair because the distance is convex.

Each UAV keeps at most ``max_barriers`` barriers, the nearest (smallest ``h``), within ``reach``.
The programme is solved exactly ([`project`][]): the optimum is the projection of ``u0`` on
the intersection of at most ``d`` active constraints and, where the speed bound is active, the
sphere; every such candidate is tried and the feasible one nearest ``u0`` is kept. Where none
is feasible (squeezed between barriers), the UAV brakes (velocity 0; with ``a_max`` the vehicle
decelerates at ``a_max``) and the run's events record it.
"""

from __future__ import annotations

from itertools import combinations
from typing import TYPE_CHECKING, Any

import numpy as np

from swarmfield.model.bodies import pairs_within
from swarmfield.model.geometry import Polygon, World
from swarmfield.model.vehicle import limit_norm

if TYPE_CHECKING:
    from swarmfield.model.scenario import Scenario

#: Relative slack on the constraints when a candidate is tested for feasibility.
FEASIBLE_SLACK = 1e-9


def _solve_subset(u0: np.ndarray, A: np.ndarray, b: np.ndarray, v_max: float) -> list[np.ndarray]:
    """The KKT candidates of one active set ``A u = b``: the projection of ``u0`` on the affine
    set, and, with a speed bound, the point of the affine set on the sphere ``|u| = v_max``
    nearest ``u0``. None where the rows are linearly dependent. Written with the projector on
    the set's directions, not a basis of them, so the result does not depend on one."""
    d = u0.shape[0]
    if A.shape[0] == 0:
        out = [u0]
        if np.isfinite(v_max):
            norm = np.linalg.norm(u0)
            out.append(u0 * (v_max / norm) if norm > 0 else np.eye(d)[0] * v_max)
        return out
    gram = A @ A.T
    if abs(np.linalg.det(gram)) <= 1e-12 * np.prod(np.diag(gram)):
        return []
    out = [u0 - A.T @ np.linalg.solve(gram, A @ u0 - b)]
    if np.isfinite(v_max) and A.shape[0] < d:
        p = A.T @ np.linalg.solve(gram, b)  # the affine set's point of least norm

        def along(v: np.ndarray) -> np.ndarray:  # v's component along the affine set
            return v - A.T @ np.linalg.solve(gram, A @ v)

        left = v_max * v_max - p @ p
        if left >= 0.0:
            toward = along(u0)
            if np.linalg.norm(toward) <= 1e-12 * (1.0 + np.linalg.norm(u0)):
                # u0 square to the set: every point on the circle is as near; take the one
                # toward the axis the set runs most along
                axes = np.array([along(e) for e in np.eye(d)])
                toward = axes[np.argmax(np.linalg.norm(axes, axis=1))]
            out.append(p + toward * (np.sqrt(left) / np.linalg.norm(toward)))
    return out


def project(
    u0: np.ndarray, A: np.ndarray, b: np.ndarray, v_max: float = np.inf
) -> tuple[np.ndarray, bool]:
    """The velocity nearest ``u0`` ``(d,)`` with ``A u <= b`` (``(k, d)``, ``(k,)``) and
    ``|u| <= v_max``, and whether one exists.

    Exact: the optimum of this strictly convex programme is a KKT point, the projection of
    ``u0`` on the set where at most ``d`` of the constraints hold with equality (and, where the
    speed bound is active, on that set's intersection with the sphere). Every such candidate is
    computed; the feasible one nearest ``u0`` is the optimum. Returns ``(zeros, False)`` where
    the constraints admit no velocity.
    """
    d = u0.shape[0]
    scale = 1.0 + float(np.max(np.abs(b), initial=0.0)) + float(np.abs(u0).max(initial=0.0))
    if np.isfinite(v_max):
        scale += v_max

    def feasible(u: np.ndarray) -> bool:
        ok = bool(np.all(A @ u <= b + FEASIBLE_SLACK * scale))
        return ok and float(u @ u) <= v_max * v_max * (1 + FEASIBLE_SLACK) + FEASIBLE_SLACK

    if feasible(u0):
        return u0.copy(), True
    best, best_cost = np.zeros(d), np.inf
    for size in range(0, min(d, A.shape[0]) + 1):
        for rows in combinations(range(A.shape[0]), size):
            for u in _solve_subset(u0, A[list(rows)], b[list(rows)], v_max):
                cost = float((u - u0) @ (u - u0))
                if cost < best_cost and feasible(u):
                    best, best_cost = u, cost
    return best, bool(np.isfinite(best_cost))


class SafetyFilter:
    """``planner.safety``: the filter of every UAV's velocity, built for one scenario.

    Parameters
    ----------
    scenario
        The scenario; its ``planner.safety`` section must be set.
    """

    def __init__(self, scenario: Scenario) -> None:
        spec = scenario.planner.safety
        assert spec is not None
        self.gamma, self.margin, self.brake = spec.gamma, spec.margin, spec.brake
        self.max_barriers = spec.max_barriers
        self.radius = scenario.radius
        self.v_max = scenario.limit("v_max")
        self.a_max = scenario.limit("a_max")
        self.dt = scenario.sim.dt
        # A polygon's nearest point bounds it by a half-space only where it is convex there; its
        # edges (each convex) always do.
        world = scenario.world
        shapes = [Polygon(s.vertices) if isinstance(s, Polygon) else s for s in world.shapes]
        self.world = World(shapes, world.dim, world.motion)
        self.reach = spec.reach
        self.infeasible = np.zeros(scenario.n, dtype=bool)
        #: The velocities the filter returned last (the vehicle flies them), ``(n, d)``.
        self.V = np.zeros((scenario.n, scenario.dim))
        self.events: list[dict[str, Any]] = []

    def _rate(self, h: np.ndarray, a: np.ndarray | None) -> np.ndarray:
        """``beta(h)``: ``gamma h``, capped with ``a_max`` by the braking speed
        ``sqrt(2 brake a h)`` (for ``h >= 0``)."""
        rate = self.gamma * h
        if a is not None:
            rate = np.minimum(rate, np.sqrt(2.0 * self.brake * a * np.maximum(h, 0.0)))
        return rate

    def _reach(self, u0: np.ndarray, obstacle_speed: float) -> float:
        """How far a barrier can be and still bind: the gap a body closes on an obstacle (at
        its speed bound, `uavs.v_max`, else twice its commanded speed, plus the obstacle's
        speed) or on another body (twice that bound), over ``1 / gamma`` or, with ``a_max``,
        over its braking distance at ``brake * a_max`` (both bodies braking for a pair), plus
        the margin and two body radii; ``planner.safety.reach`` overrides it."""
        if self.reach is not None:
            return self.reach
        own = (
            float(self.v_max.max())
            if self.v_max is not None
            else 2.0 * float(np.linalg.norm(u0, axis=1).max(initial=0.0))
        )
        gap = 0.0
        for speed, brakes in ((own + obstacle_speed, 1.0), (2.0 * own, 2.0)):
            gap = max(gap, speed / self.gamma)
            if self.a_max is not None:
                decel = brakes * self.brake * float(self.a_max.min())
                gap = max(gap, speed * speed / (2.0 * decel))
        return gap + self.margin + 2.0 * float(self.radius.max())

    def _obstacle_velocity(self, t: float) -> np.ndarray:
        """``(m, d)``: each obstacle's velocity over the step from ``t``, its displacement over
        the step divided by ``dt`` (zero for a world that does not move)."""
        motion = self.world.motion
        if motion is None:
            return np.zeros((self.world.n_obstacles, self.world.dim))
        after = motion.displacement(round(t + self.dt, 12))
        return (after - motion.displacement(t)) / self.dt

    def barriers(
        self, t: float, X: np.ndarray, u0: np.ndarray
    ) -> list[tuple[np.ndarray, np.ndarray]]:
        """Each UAV's constraints ``(A, b)`` at time ``t``, ``A u <= b``: the ``max_barriers``
        nearest (by the gap beyond the margin, in metres; for a pair the surfaces' distance less
        the margin)."""
        n, d = X.shape
        v_obs = self._obstacle_velocity(t)
        speed = float(np.linalg.norm(v_obs, axis=1).max(initial=0.0))
        reach = self._reach(u0, speed)
        rows: list[list[tuple[float, np.ndarray, float]]] = [[] for _ in range(n)]
        world: World = self.world.at(t)
        if world.n_obstacles:
            c = world.query(X, reach)
            h = c.dist - self.radius[c.uav] - self.margin
            a = None if self.a_max is None else self.a_max[c.uav]
            bound = self._rate(h, a) - np.einsum("pd,pd->p", c.normal, v_obs[c.obstacle])
            for k in range(c.uav.shape[0]):
                rows[c.uav[k]].append((float(h[k]), -c.normal[k], float(bound[k])))
        i, j = pairs_within(X, reach)
        if i.size:
            gap = X[i] - X[j]
            rho = np.linalg.norm(gap, axis=1)
            D = self.radius[i] + self.radius[j] + self.margin
            h = rho * rho - D * D
            rate = self.gamma * h
            if self.a_max is not None:
                # the braking speed on the pair's distance, as a rate of h = rho^2 - D^2
                both = self.a_max[i] + self.a_max[j]
                stop = np.sqrt(2 * self.brake * both * np.maximum(rho - D, 0))
                rate = np.minimum(rate, 2 * rho * stop)
            # Each UAV takes half of what the pair may still close beyond what it closes now,
            # the other keeping its present velocity as the reference: the halves add up to the
            # pair constraint, and a pair flying together (closing nothing) is not slowed.
            closing = -2.0 * np.einsum("pd,pd->p", gap, self.V[i] - self.V[j])
            half = (rate - closing) / 2.0
            own_i = -2.0 * np.einsum("pd,pd->p", gap, self.V[i])
            own_j = 2.0 * np.einsum("pd,pd->p", gap, self.V[j])
            surface = rho - D  # kept nearest first, in metres like an obstacle's h
            for k in range(i.shape[0]):
                rows[i[k]].append((float(surface[k]), -2.0 * gap[k], float(own_i[k] + half[k])))
                rows[j[k]].append((float(surface[k]), 2.0 * gap[k], float(own_j[k] + half[k])))
        out = []
        for r in rows:
            r.sort(key=lambda item: item[0])
            r = r[: self.max_barriers]
            A = np.array([a for _, a, _ in r]).reshape(len(r), d)
            out.append((A, np.array([b for _, _, b in r])))
        return out

    def filter(self, t: float, X: np.ndarray, u0: np.ndarray) -> np.ndarray:
        """The safe velocity commands ``(n, d)`` nearest the planner's ``u0`` at positions
        ``X`` and time ``t``; a UAV without one brakes (command 0), and each start of such a
        stretch is an event ``safety_infeasible``.

        With ``uavs.a_max`` the programme chooses the velocity flown next, within
        ``a_max dt`` of the present one `V` (what the vehicle can reach in one step), nearest
        the one the vehicle would fly for ``u0``, so the acceleration budget goes where the
        barriers need it (a command the vehicle could not follow in one step might spend it on
        a turn while the body drifts into an obstacle). The returned command is that
        velocity, which the vehicle then flies.
        """
        V = self.V
        u = u0.copy() if self.v_max is None else limit_norm(u0, self.v_max)
        nominal = u if self.a_max is None else V + limit_norm(u - V, self.a_max * self.dt)
        for i, (A, b) in enumerate(self.barriers(t, X, u0)):
            if self.a_max is None:
                cap = np.inf if self.v_max is None else float(self.v_max[i])
                u[i], ok = project(nominal[i], A, b, cap)
            else:  # in the step's change of velocity w = V' - V, |w| <= a_max dt
                w, ok = project(nominal[i] - V[i], A, b - A @ V[i], float(self.a_max[i]) * self.dt)
                u[i] = V[i] + w if ok else 0.0
            if not ok and not self.infeasible[i]:
                self.events.append({"kind": "safety_infeasible", "uav": i + 1, "t": t})
            self.infeasible[i] = not ok
        if self.v_max is not None:
            u = limit_norm(u, self.v_max)
        if self.a_max is not None:  # braking: what the vehicle flies for a command of 0
            u = V + limit_norm(u - V, self.a_max * self.dt)
        self.V = u
        return u
