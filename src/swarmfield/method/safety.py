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

Each UAV keeps at most ``max_barriers`` barriers, the nearest (smallest ``h``), of the obstacles
and bodies near enough for their barrier to bind (``reach``).
The programme is solved exactly ([`project`][]): the optimum is the projection of ``u0`` on
the intersection of at most ``d`` active constraints and, where the speed bound is active, the
sphere; every such candidate is tried and the feasible one nearest ``u0`` is kept. Where none
is feasible (squeezed between barriers), the UAV brakes (velocity 0; with ``a_max`` the vehicle
decelerates at ``a_max``) and the run's events record it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from swarmfield.model.bodies import pairs_within
from swarmfield.model.geometry import Polygon, World
from swarmfield.model.vehicle import limit_norm

if TYPE_CHECKING:
    from swarmfield.model.scenario import Scenario

#: Relative slack on the constraints when a candidate is tested for feasibility.
FEASIBLE_SLACK = 1e-9


#: Rows of the programme's scratch vectors ([`programme_scratch`][]; the last ``d`` hold the
#: axes).
BEST, CAND, P, TOWARD, WORK, AXES = range(6)

# The programme below is written one number at a time, as the compiled engine runs it (it
# compiles these very functions, `swarmfield.engine.compiled.safety`), so both engines choose
# the same velocity to the bit: where two barriers are nearly parallel their small systems are
# ill-conditioned, and two ways of rounding would part there.


def programme_scratch(d: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Scratch of [`project_into`][] in ``d`` dimensions: vectors ``(5 + d, d)`` (rows named
    `BEST` ... `AXES`), a Gram matrix, its copy to eliminate and two right-hand sides
    ``(10, 3)``, and the rows of an active set ``(3,)``."""
    return np.zeros((5 + d, d)), np.zeros((10, 3)), np.zeros(3, dtype=np.int64)


def _norm(v: np.ndarray) -> float:
    """Euclidean norm, summed in axis order."""
    s = 0.0
    for a in range(v.shape[0]):
        s += v[a] * v[a]
    return np.sqrt(s)


def _solve(G: np.ndarray, R: np.ndarray, s: int, cols: int) -> float:
    """Solve ``G y = R[c]`` for the first ``cols`` rows of ``R`` (right-hand sides, replaced by
    the solutions) by Gaussian elimination with partial pivoting on the ``s x s`` system ``G``
    (changed); returns ``det(G)`` (0 where a pivot vanishes)."""
    det = 1.0
    for c in range(s):
        piv = c
        for r in range(c + 1, s):
            if abs(G[r, c]) > abs(G[piv, c]):
                piv = r
        if piv != c:
            det = -det
            for q in range(s):
                G[c, q], G[piv, q] = G[piv, q], G[c, q]
            for k in range(cols):
                R[k, c], R[k, piv] = R[k, piv], R[k, c]
        det *= G[c, c]
        if G[c, c] == 0.0:
            return 0.0
        for r in range(c + 1, s):
            f = G[r, c] / G[c, c]
            for q in range(c, s):
                G[r, q] -= f * G[c, q]
            for k in range(cols):
                R[k, r] -= f * R[k, c]
    for k in range(cols):
        for r in range(s - 1, -1, -1):
            acc = R[k, r]
            for q in range(r + 1, s):
                acc -= G[r, q] * R[k, q]
            R[k, r] = acc / G[r, r]
    return det


def slack_scale(u0: np.ndarray, b: np.ndarray, k: int, v_max: float) -> float:
    """The size the feasibility slack is relative to: 1 plus the largest bound, the largest
    component of ``u0`` and the speed bound."""
    most_b, most_u = 0.0, 0.0
    for r in range(k):
        most_b = max(most_b, abs(b[r]))
    for a in range(u0.shape[0]):
        most_u = max(most_u, abs(u0[a]))
    scale = 1.0 + most_b + most_u
    if np.isfinite(v_max):
        scale += v_max
    return scale


def feasible(
    u: np.ndarray, A: np.ndarray, b: np.ndarray, k: int, v_max: float, scale: float
) -> bool:
    """``A[:k] u <= b[:k]`` and ``|u| <= v_max``, each within a relative `FEASIBLE_SLACK`."""
    for r in range(k):
        s = 0.0
        for a in range(u.shape[0]):
            s += A[r, a] * u[a]
        if not s <= b[r] + FEASIBLE_SLACK * scale:
            return False
    uu = 0.0
    for a in range(u.shape[0]):
        uu += u[a] * u[a]
    return uu <= v_max * v_max * (1 + FEASIBLE_SLACK) + FEASIBLE_SLACK


def _violated(u: np.ndarray, A: np.ndarray, b: np.ndarray, r: int) -> bool:
    """Whether ``u`` breaks row ``r``, ``A[r] u > b[r]`` (without the slack)."""
    s = 0.0
    for a in range(u.shape[0]):
        s += A[r, a] * u[a]
    return s > b[r]


def _try(
    u: np.ndarray, u0: np.ndarray, A: np.ndarray, b: np.ndarray, k: int, v_max: float,
    scale: float, best: np.ndarray, best_cost: float,
) -> float:  # fmt: skip
    """Keep candidate ``u`` in ``best`` if it is feasible and nearer ``u0`` than the best so
    far; the new best cost."""
    cost = 0.0
    for a in range(u.shape[0]):
        cost += (u[a] - u0[a]) * (u[a] - u0[a])
    if cost < best_cost and feasible(u, A, b, k, v_max, scale):
        for a in range(u.shape[0]):
            best[a] = u[a]
        return cost
    return best_cost


def _along(
    v: np.ndarray, A: np.ndarray, rows: np.ndarray, s: int, gram: np.ndarray, G: np.ndarray,
    R: np.ndarray, out: np.ndarray,
) -> None:  # fmt: skip
    """``v``'s component along the affine set of the active ``rows[:s]``,
    ``v - A^T gram^-1 A v``, into ``out``."""
    for q in range(s):
        for c in range(s):
            G[q, c] = gram[q, c]
        acc = 0.0
        for a in range(v.shape[0]):
            acc += A[rows[q], a] * v[a]
        R[0, q] = acc
    _solve(G, R, s, 1)
    for a in range(v.shape[0]):
        acc = 0.0
        for q in range(s):
            acc += A[rows[q], a] * R[0, q]
        out[a] = v[a] - acc


def _subset(
    u0: np.ndarray, A: np.ndarray, b: np.ndarray, k: int, v_max: float, scale: float,
    rows: np.ndarray, s: int, vw: np.ndarray, sq: np.ndarray, best: np.ndarray,
    best_cost: float,
) -> float:  # fmt: skip
    """Try the KKT candidates of the active set ``A[rows[:s]] u = b[rows[:s]]`` against
    ``best``: the projection of ``u0`` on the affine set and, with a speed bound, the point of
    the affine set on the sphere ``|u| = v_max`` nearest ``u0``; none where the rows are
    linearly dependent. Written with the projector on the set's directions, not a basis of
    them, so the result does not depend on one. Returns the new best cost."""
    d = u0.shape[0]
    cand, p, toward, work, axes = vw[CAND], vw[P], vw[TOWARD], vw[WORK], vw[AXES:]
    gram, G, R = sq[0:3], sq[3:6], sq[6:10]
    if s == 0:
        best_cost = _try(u0, u0, A, b, k, v_max, scale, best, best_cost)
        if np.isfinite(v_max):
            size = _norm(u0)
            for a in range(d):
                if size > 0:
                    cand[a] = u0[a] * (v_max / size)
                else:
                    cand[a] = v_max if a == 0 else 0.0
            best_cost = _try(cand, u0, A, b, k, v_max, scale, best, best_cost)
        return best_cost
    diag = 1.0
    for q in range(s):
        for c in range(s):
            acc = 0.0
            for a in range(d):
                acc += A[rows[q], a] * A[rows[c], a]
            gram[q, c] = acc
            G[q, c] = acc
        diag *= gram[q, q]
        acc = 0.0
        for a in range(d):
            acc += A[rows[q], a] * u0[a]
        R[0, q] = acc - b[rows[q]]
        R[1, q] = b[rows[q]]
    if abs(_solve(G, R, s, 2)) <= 1e-12 * diag:
        return best_cost
    for a in range(d):
        acc, acc_p = 0.0, 0.0
        for q in range(s):
            acc += A[rows[q], a] * R[0, q]
            acc_p += A[rows[q], a] * R[1, q]
        cand[a] = u0[a] - acc  # the projection on the affine set
        p[a] = acc_p  # the affine set's point of least norm
    best_cost = _try(cand, u0, A, b, k, v_max, scale, best, best_cost)
    if not (np.isfinite(v_max) and s < d):
        return best_cost
    pp = 0.0
    for a in range(d):
        pp += p[a] * p[a]
    left = v_max * v_max - pp
    if not left >= 0.0:
        return best_cost
    _along(u0, A, rows, s, gram, G, R, toward)
    if _norm(toward) <= 1e-12 * (1.0 + _norm(u0)):
        # u0 square to the set: every point on the circle is as near; take the one toward
        # the axis the set runs most along
        most, pick = -1.0, 0
        for e in range(d):
            for a in range(d):
                work[a] = 1.0 if a == e else 0.0
            _along(work, A, rows, s, gram, G, R, axes[e])
            size = _norm(axes[e])
            if size > most:
                most, pick = size, e
        for a in range(d):
            toward[a] = axes[pick, a]
    size = _norm(toward)
    for a in range(d):
        cand[a] = p[a] + toward[a] * (np.sqrt(left) / size)
    return _try(cand, u0, A, b, k, v_max, scale, best, best_cost)


def project_into(
    u0: np.ndarray, A: np.ndarray, b: np.ndarray, k: int, v_max: float, vw: np.ndarray,
    sq: np.ndarray, rows: np.ndarray, out: np.ndarray,
) -> bool:  # fmt: skip
    """[`project`][] on the first ``k`` rows of ``A`` and ``b`` with the scratch of
    [`programme_scratch`][], the velocity into ``out``; whether one exists."""
    d = u0.shape[0]
    scale = slack_scale(u0, b, k, v_max)
    if feasible(u0, A, b, k, v_max, scale):
        for a in range(d):
            out[a] = u0[a]
        return True
    best = vw[BEST]
    for a in range(d):
        best[a] = 0.0
    cost = _subset(u0, A, b, k, v_max, scale, rows, 0, vw, sq, best, np.inf)
    # Inside the speed bound the optimum's active set holds a row u0 violates (were they all
    # kept, u0 itself would be the projection on them), so a set without one is skipped.
    every = not _norm(u0) <= v_max
    for r0 in range(k):  # every active set of at most d rows, in lexicographic order
        rows[0] = r0
        any0 = every or _violated(u0, A, b, r0)
        if any0:
            cost = _subset(u0, A, b, k, v_max, scale, rows, 1, vw, sq, best, cost)
        if d < 2:
            continue
        for r1 in range(r0 + 1, k):
            rows[1] = r1
            any1 = any0 or _violated(u0, A, b, r1)
            if any1:
                cost = _subset(u0, A, b, k, v_max, scale, rows, 2, vw, sq, best, cost)
            if d < 3:
                continue
            for r2 in range(r1 + 1, k):
                rows[2] = r2
                if any1 or _violated(u0, A, b, r2):
                    cost = _subset(u0, A, b, k, v_max, scale, rows, 3, vw, sq, best, cost)
    for a in range(d):
        out[a] = best[a]
    return bool(np.isfinite(cost))


#: The functions of the programme, which the compiled engine compiles as they are.
PROGRAMME = (_norm, slack_scale, feasible, _violated, _solve, _try, _along, _subset, project_into)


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
    vw, sq, rows = programme_scratch(d)
    out = np.zeros(d)
    A = np.ascontiguousarray(A, dtype=float).reshape(-1, d)
    b = np.asarray(b, dtype=float)
    ok = project_into(u0, A, b, A.shape[0], float(v_max), vw, sq, rows, out)
    return out, ok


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

    def _reach(self, u0: np.ndarray, obstacle_speed: float) -> tuple[float, float]:
        """How far an obstacle and another body can be and their barriers still bind: the gap
        a body closes on an obstacle (at its speed bound, `uavs.v_max`, else twice its
        commanded speed, plus the obstacle's speed) over ``1 / gamma`` or, with ``a_max``, over
        its braking distance at ``brake * a_max``, plus the margin and a body radius; on
        another body the same at twice the speed bound, both bodies braking, plus two radii.
        An obstacle's barrier farther than its reach holds for every velocity the UAV may take,
        so leaving it out changes nothing; ``planner.safety.reach`` overrides both."""
        if self.reach is not None:
            return self.reach, self.reach
        own = (
            float(self.v_max.max())
            if self.v_max is not None
            else 2.0 * float(np.linalg.norm(u0, axis=1).max(initial=0.0))
        )
        reach = []
        for speed, bodies in ((own + obstacle_speed, 1.0), (2.0 * own, 2.0)):
            gap = speed / self.gamma
            if self.a_max is not None:
                decel = bodies * self.brake * float(self.a_max.min())
                gap = max(gap, speed * speed / (2.0 * decel))
            reach.append(gap + self.margin + bodies * float(self.radius.max()))
        return reach[0], reach[1]

    def _obstacle_velocity(self, t: float) -> np.ndarray:
        """``(m, d)``: each obstacle's velocity over the step from ``t``, its displacement over
        the step (to the next step's time, as the loop computes it) divided by ``dt`` (zero for
        a world that does not move)."""
        motion = self.world.motion
        if motion is None:
            return np.zeros((self.world.n_obstacles, self.world.dim))
        after = motion.displacement(round((round(t / self.dt) + 1) * self.dt, 12))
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
        reach, apart_reach = self._reach(u0, speed)
        rows: list[list[tuple[float, np.ndarray, float]]] = [[] for _ in range(n)]
        world: World = self.world.at(t)
        if world.n_obstacles:
            c = world.query(X, reach)
            h = c.dist - self.radius[c.uav] - self.margin
            a = None if self.a_max is None else self.a_max[c.uav]
            bound = self._rate(h, a) - np.einsum("pd,pd->p", c.normal, v_obs[c.obstacle])
            for k in range(c.uav.shape[0]):
                rows[c.uav[k]].append((float(h[k]), -c.normal[k], float(bound[k])))
        i, j = pairs_within(X, apart_reach)
        apart = np.linalg.norm(X[i] - X[j], axis=1) > 0  # a coincident pair has no direction
        i, j = i[apart], j[apart]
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
