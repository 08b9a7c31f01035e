"""Escaping local minima (paper section 3.3): detection, plain and deflected simulated annealing.

A UAV is **trapped** when it is inside some obstacle's influence zone, farther than
``goal_margin`` from its target, and has moved less than ``stall_distance`` over the last
stall window (``window``, or one derived from the run's time step and speed limit,
[`stall_window`][swarmfield.model.sections.EscapeSpec.stall_window]; for the deflected escape also
``theta_c > pi / c``); with ``detection: lookahead`` the leader is also taken as trapped when
its own field, followed ahead of it, stalls. It then **flies** out: its velocity is the
controller (eq. 19) applied to the escape force ``F_e`` of constant magnitude
``||F_rep(t_s)||`` (for a look-ahead start, the attraction where the UAV is), while the other
UAVs fly on. With ``follow: trail`` a follower whose straight
way to its slot ``X_1 - D_i`` (eq. 2) is blocked aims at the newest point of the leader's
trail it can see instead, with its links cut, so it follows the leader out of a trap rather
than into the wall its slot lies behind.

The annealing decides where ``F_e`` points. Every ``step`` units of path flown (or every Euler
step, ``step_mode: controller``, as printed) it proposes a new heading, refuses it outright if
the segment ``step`` ahead comes within ``clearance`` of an obstacle, and otherwise takes it by
the Metropolis rule (eq. 20) on the chosen energy; the temperature cools geometrically,
``T <- beta T`` (eq. 21).

``random`` (planner ``sa-apf``)
    A uniformly random heading; the energy is the total potential ``U``, as in the SA-APF
    literature.
``deflected`` (planner ``dsa-aapf``, eqs. 22-23)
    ``F_e`` starts as ``F_rep(t_s)`` (or turned from it by one of ``start_turns``, the one
    whose traced arc is shortest) and turns by ``theta ~ U(0, theta_max]`` toward ``F_att``,
    ``theta_max = theta_c - pi / c`` capped at ``max_rotation``, and (with ``stop_turning``)
    no further than ``F_att(t_s)``. A heading into a wall slides along it.

Escaped: ``min_distance`` from the trap and either the way to the target clear
(``escape_test: sight``) or, as printed, the angle between ``X - X_trap`` and ``F_e(t_s)`` at
least ``theta0`` (``escape_test: angle``). Rotation sense in 2D: ``direction_rule: trace``
traces both senses (from every start turn) as deterministic arcs and takes the shorter way
out; ``cross`` is clockwise
when ``cross(F_att, F_att - F_rep) < 0``; ``angles`` is the paper's literal polar angle
comparison, which goes wrong across +-pi. In 3D the force turns in the plane of ``F_rep`` and
``F_att``.

``docs/escape.md`` gives every parameter's default, the literal reading of each, and the
measurements behind each difference.
"""

from __future__ import annotations

from collections import deque
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from swarmfield.method.planners import Field, FieldPlanner
    from swarmfield.model.sections import EscapeSpec

#: Most points of the leader's trail kept for ``follow: trail`` (the newest; 300 units of
#: path at the default ``step``).
MAX_TRAIL = 1000
#: Rotation cap (degrees) used where the paper's interval ``(0, theta_c - pi/c]`` is empty
#: and no ``max_rotation`` is set.
FALLBACK_ROTATION_DEG = 10.0


def rotation_sense(f_att: np.ndarray, f_rep: np.ndarray, rule: str = "cross") -> np.ndarray:
    """Escape rotation sense in 2D, ``+1`` counter-clockwise or ``-1`` clockwise, per row.

    Parameters
    ----------
    f_att, f_rep
        ``(p, 2)`` attractive and repulsive forces at the trap.
    rule
        ``"cross"``: clockwise when ``cross(F_att, F_att - F_rep) < 0``, i.e. ``F_rep`` lies
        clockwise of ``F_att`` (the short way from ``F_rep`` to ``F_att`` is clockwise).
        ``"angles"``: the paper's literal test, clockwise when ``theta_a > theta_b`` with
        ``theta_a``, ``theta_b`` the polar angles of ``F_att`` and ``F_att - F_rep`` in
        ``(-pi, pi]``; wrong when the two straddle the negative x axis.
    """
    diff = f_att - f_rep
    if rule in ("cross", "trace"):  # "trace" starts from "cross" (see Escape._trace)
        cross = f_att[:, 0] * diff[:, 1] - f_att[:, 1] * diff[:, 0]
        return np.where(cross < 0, -1.0, 1.0)
    if rule == "angles":
        theta_a = np.arctan2(f_att[:, 1], f_att[:, 0])
        theta_b = np.arctan2(diff[:, 1], diff[:, 0])
        return np.where(theta_a > theta_b, -1.0, 1.0)
    raise ValueError(f"direction_rule: unknown {rule!r}")


def rotation_basis(
    f_att: np.ndarray, f_rep: np.ndarray, rule: str = "cross"
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Orthonormal pair ``(a, b)`` so that ``F_e(phi) = ||F_e|| (cos phi a + sin phi b)``.

    ``a = F_rep / ||F_rep||``; ``b`` is ``a`` turned 90 degrees in the escape's rotation sense.
    In 2D the sense comes from [`rotation_sense`][] (``b = sense * perp(a)``, so
    ``cos phi a + sin phi b = R(sense phi) a``, the matrices of eq. 22); in 3D ``b`` is the part of
    ``F_att`` orthogonal to ``a``, normalised (any perpendicular when the forces are parallel).
    Also returns the sense, ``+1``/``-1`` in 2D and ``0`` in 3D.
    """
    a = f_rep / np.linalg.norm(f_rep, axis=1, keepdims=True)
    if a.shape[1] == 2:
        sense = rotation_sense(f_att, f_rep, rule)
        b = sense[:, None] * np.stack([-a[:, 1], a[:, 0]], axis=1)
        return a, b, sense
    along = f_att - np.einsum("pd,pd->p", f_att, a)[:, None] * a
    norm = np.linalg.norm(along, axis=1)
    flat = norm < 1e-12 * (1.0 + np.linalg.norm(f_att, axis=1))
    if flat.any():  # F_att parallel to F_rep: any perpendicular will do
        helper = np.where(np.abs(a[flat, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])
        along[flat] = np.cross(a[flat], helper)
        norm[flat] = np.linalg.norm(along[flat], axis=1)
    return a, along / norm[:, None], np.zeros(a.shape[0])


def angle_between(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Angle in ``[0, pi]`` between rows of ``u`` and ``v`` (0 where either is zero)."""
    nu, nv = np.linalg.norm(u, axis=1), np.linalg.norm(v, axis=1)
    ok = (nu > 0) & (nv > 0)
    cos = np.zeros(u.shape[0])
    cos[ok] = np.einsum("pd,pd->p", u[ok], v[ok]) / (nu[ok] * nv[ok])
    out = np.arccos(np.clip(cos, -1.0, 1.0))
    out[~ok] = 0.0
    return out


class StallDetector:
    """How far each UAV's average position moved over the last window.

    The window's older and newer halves are averaged separately and compared, so a UAV that
    chatters in a minimum (large steps to and fro, no net progress) counts as stalled, while
    one that slows down but keeps going does not. The half sums are updated as positions enter,
    cross the middle of and leave the window (constant cost per step, whatever the window) and
    recomputed exactly once per window, so rounding does not accumulate.
    """

    def __init__(self, n: int, d: int, window_steps: int) -> None:
        self.half = max(1, window_steps // 2)
        self.history = np.zeros((2 * self.half, n, d))
        self.count = 0
        self.filled = np.zeros(n, dtype=np.int64)  # positions pushed since the last forget
        self.older = np.zeros((n, d))
        self.newer = np.zeros((n, d))

    def push(self, X: np.ndarray) -> np.ndarray:
        """Record ``X``; return each UAV's net movement over the window (``nan`` until full)."""
        size, half = self.history.shape[0], self.half
        slot = self.count % size  # the oldest position, leaving the window
        middle = (self.count + half) % size  # the oldest of the newer half, crossing over
        self.older += self.history[middle] - self.history[slot]
        self.newer += X - self.history[middle]
        self.history[slot] = X
        self.count += 1
        self.filled += 1
        if self.count % size == 0:
            order = (self.count + np.arange(size)) % size  # oldest first
            self.older = self.history[order[:half]].sum(axis=0)
            self.newer = self.history[order[half:]].sum(axis=0)
        # The half means are half a window apart: double to get the window's movement.
        moved = 2.0 * np.linalg.norm(self.newer - self.older, axis=1) / half
        return np.where(self.filled >= size, moved, np.nan)

    def forget(self, uavs: np.ndarray) -> None:
        """Start the window afresh for these UAVs."""
        self.history[:, uavs] = 0.0
        self.older[uavs] = 0.0
        self.newer[uavs] = 0.0
        self.filled[uavs] = 0


class Escape:
    """Escape state of every UAV of one run, driven by a planner's [`step`][FieldPlanner.step].

    An escaping UAV flies: its velocity is the scenario's controller (eq. 19) applied to the
    escape force ``F_e`` (plus the local repulsion with ``with_repulsion``), so it keeps the
    speeds of the rest of the run. The annealing decides where ``F_e`` points: one iteration
    (a candidate turn of ``F_e`` and the Metropolis rule) every ``step`` units of path flown
    (``step_mode: distance``), or every Euler step as printed (``step_mode: controller``).

    Parameters
    ----------
    planner
        The planner whose potential is the annealing energy.
    settings
        ``planner.escape`` of the scenario (angles in degrees).
    deflected
        ``True`` for the deflected escape of eqs. 22-23, ``False`` for plain SA.
    """

    def __init__(self, planner: FieldPlanner, settings: EscapeSpec, deflected: bool) -> None:
        self.planner = planner
        self.s = settings
        self.theta0 = np.radians(settings.theta0)
        self.max_rotation = (
            None if settings.max_rotation is None else np.radians(settings.max_rotation)
        )
        self.deflected = deflected
        sc = planner.scenario
        self.path_clearance = settings.clearance + float(sc.radius.max())
        n, d = sc.n, sc.dim
        self.dt = sc.sim.dt
        steps = settings.stall_steps(self.dt, sc.limit("v_max"))
        self.detector = StallDetector(n, d, max(2, steps))
        self.active = np.zeros(n, dtype=bool)
        self.attempts = np.zeros(n, dtype=int)
        self.trap = np.zeros((n, d))
        self.a = np.zeros((n, d))
        self.b = np.zeros((n, d))
        self.heading = np.zeros((n, d))
        self.phi = np.zeros(n)
        self.phi_cap = np.full(n, np.inf)
        self.theta_max = np.zeros(n)
        self.magnitude = np.zeros(n)
        self.temperature = np.zeros(n)
        self.iterations = np.zeros(n, dtype=int)
        self.accepted = np.zeros(n, dtype=int)
        self.flown = np.zeros(n)
        self.last = sc.start.copy()
        self.event = np.full(n, -1)
        self.lookahead_every = max(1, steps)
        # the leader's path, a point every `step`, the newest MAX_TRAIL kept
        self.trail: deque[np.ndarray] = deque([sc.start[0].copy()], maxlen=MAX_TRAIL)
        self.following = np.zeros(n, dtype=bool)
        self.trail_point = np.zeros((n, d))

    def targets(self, goals: np.ndarray) -> np.ndarray:
        """The targets ``goals`` with a trail point in place of each hidden slot
        (``follow: trail``, `_track`)."""
        if not self.following.any():
            return goals
        goals = goals.copy()
        goals[self.following] = self.trail_point[self.following]
        return goals

    def _track(self, X: np.ndarray) -> None:
        """Extend the leader's trail and, every window, point each follower whose straight way
        to its slot ``X_1 - D_i`` is blocked at the newest trail point it can see (none seen:
        the slot stays)."""
        if np.linalg.norm(X[0] - self.trail[-1]) >= self.s.step:
            self.trail.append(X[0].copy())
        if self.detector.count % self.lookahead_every:
            return
        slots = self.planner.slots(X)
        hidden = np.flatnonzero(~self._path_clear(X[1:], slots[1:])) + 1
        self.following[:] = False
        if hidden.size == 0:
            return
        trail = np.array(self.trail)[::-1]  # newest first
        k = trail.shape[0]
        seen = self._path_clear(np.repeat(X[hidden], k, axis=0), np.tile(trail, (hidden.size, 1)))
        seen = seen.reshape(hidden.size, k)
        found = seen.any(axis=1)
        first = np.argmax(seen, axis=1)
        self.following[hidden[found]] = True
        self.trail_point[hidden[found]] = trail[first[found]]

    def suspended(self, X: np.ndarray) -> np.ndarray | None:
        """Which communication links (rows of ``formation.edges``) are cut at positions
        ``X``, or ``None`` when none is (``suspend_links``): ``escaping``, every link of an
        escaping UAV; ``blocked``, every link whose straight line runs through an obstacle;
        ``never``."""
        mode = self.s.suspend_links
        edges = self.planner.formation.edges
        if mode == "never" or edges.size == 0:
            return None
        if mode == "escaping":
            apart = self.active | self.following
            cut = apart[edges[:, 0]] | apart[edges[:, 1]]
        else:
            cut = ~self.planner.world.segments_clear(X[edges[:, 0]], X[edges[:, 1]])
        return cut if cut.any() else None

    # -- detection ------------------------------------------------------------------------
    def _start(
        self,
        t: float,
        X: np.ndarray,
        new: np.ndarray,
        f_att: np.ndarray,
        f_rep: np.ndarray,
        goals: np.ndarray,
        magnitude: np.ndarray | None = None,
    ) -> None:
        """Begin escapes of the UAVs ``new`` from where they are; ``f_att`` and ``f_rep`` are
        the forces at the trap (rows of ``new``), ``goals`` their targets; ``F_e`` has the
        magnitude ``||f_rep||`` (section 3.3) unless ``magnitude`` is given."""
        s = self.s
        self.active[new] = True
        self.attempts[new] += 1
        self.trap[new] = X[new]
        self.temperature[new] = s.t0
        self.iterations[new] = 0
        self.accepted[new] = 0
        self.flown[new] = 0.0
        self.detector.forget(new)
        self.magnitude[new] = np.linalg.norm(f_rep, axis=1) if magnitude is None else magnitude
        sense = np.zeros(new.size)
        if self.deflected:
            a, b, sense = rotation_basis(f_att, f_rep, s.direction_rule)
            theta_c = angle_between(f_rep, f_att)
            room = theta_c - np.pi / s.c
            # Where theta_c <= pi / c the paper's interval is empty; fall back on the cap.
            cap = np.inf if self.max_rotation is None else self.max_rotation
            fallback = np.radians(FALLBACK_ROTATION_DEG) if cap == np.inf else cap
            theta_max = np.where(room > 0, np.minimum(room, cap), fallback)
            phi_cap = theta_c if s.stop_turning else np.full(new.size, np.inf)
            phi = np.zeros(new.size)
            if s.direction_rule == "trace":
                turned, phi = self._shortest_arc(X[new], goals, a, b, theta_max, phi_cap)
                sense = np.where(np.einsum("pd,pd->p", turned, b) < 0, -sense, sense)
                b = turned
            self.a[new], self.b[new] = a, b
            self.theta_max[new], self.phi_cap[new] = theta_max, phi_cap
            self.phi[new] = phi
            self.heading[new] = np.cos(phi)[:, None] * a + np.sin(phi)[:, None] * b
        else:
            self.heading[new] = self._random_directions(new.size, X.shape[1])
        events = self.planner.events
        for k, i in enumerate(new):
            self.event[i] = len(events)
            events.append(
                {
                    "kind": "escape",
                    "uav": int(i) + 1,
                    "t_start": t,
                    "t_end": None,
                    "strategy": "deflected" if self.deflected else "random",
                    "direction": _sense_name(sense[k], X.shape[1], self.deflected),
                    "start_turn": float(np.degrees(self.phi[i])),
                    "trap": X[i].tolist(),
                    "outcome": "unfinished",
                    "iterations": 0,
                    "accepted": 0,
                    "path": 0.0,
                }
            )

    def _shortest_arc(
        self,
        X: np.ndarray,
        goals: np.ndarray,
        a: np.ndarray,
        b: np.ndarray,
        theta_max: np.ndarray,
        phi_cap: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """The sense and start of the shortest way out (`_trace`): ``b`` turned round
        where an arc turning the other way (eq. 22's other sense) is shorter, and the turn
        from ``F_rep`` (one of ``start_turns``, at most ``phi_cap``) the arc starts at. Where
        no arc gets out, the rule's sense and ``F_rep`` itself stay."""
        p = X.shape[0]
        starts = np.radians(np.asarray(self.s.start_turns, dtype=float))
        k = 2 * starts.size  # candidates: both senses x every start turn
        phi0 = np.minimum(np.repeat(starts, 2 * p).reshape(k, p), phi_cap)
        length = self._trace(
            np.tile(X, (k, 1)),
            np.tile(a, (k, 1)),
            np.tile(np.concatenate([b, -b]), (starts.size, 1)),
            np.tile(theta_max / 2, k),
            np.tile(phi_cap, k),
            np.tile(goals, (k, 1)),
            phi0.ravel(),
        ).reshape(k, p)
        # the first (the rule's sense, F_rep itself) on ties, and where no arc gets out
        best = np.argmin(length, axis=0)
        cols = np.arange(p)
        flip = (best % 2 == 1)[:, None]
        return np.where(flip, -b, b), phi0[best, cols]

    def _random_directions(self, count: int, d: int) -> np.ndarray:
        """Uniformly random unit vectors, from ``d - 1`` uniform numbers each (an angle in
        2D; a height and an angle in 3D, uniform on the sphere by Archimedes' hat-box
        theorem), so the compiled engine can draw the same ones."""
        u = self.planner.rng.random((count, d - 1))
        if d == 2:
            angle = 2.0 * np.pi * u[:, 0]
            return np.stack([np.cos(angle), np.sin(angle)], axis=1)
        z = 2.0 * u[:, 0] - 1.0
        angle = 2.0 * np.pi * u[:, 1]
        r = np.sqrt(1.0 - z * z)
        return np.stack([r * np.cos(angle), r * np.sin(angle), z], axis=1)

    # -- one annealing iteration for the UAVs idx ------------------------------------------
    def _candidates(self, X: np.ndarray, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Candidate headings (unit rows) and the turns that lead to them."""
        if self.deflected:
            theta = self.theta_max[idx] * (1.0 - self.planner.rng.random(idx.size))
            theta = np.minimum(theta, np.maximum(self.phi_cap[idx] - self.phi[idx], 0.0))
            phi = self.phi[idx] + theta
            heading = np.cos(phi)[:, None] * self.a[idx] + np.sin(phi)[:, None] * self.b[idx]
            return heading, theta
        return self._random_directions(idx.size, X.shape[1]), np.zeros(idx.size)

    def _path_clear(self, start: np.ndarray, end: np.ndarray) -> np.ndarray:
        """Whether the straight paths stay ``clearance`` (plus the largest body radius) away
        from every obstacle."""
        return self.planner.world.segments_clear(start, end, self.path_clearance)

    def _deflectable(self, f_att: np.ndarray, f_rep: np.ndarray) -> np.ndarray:
        """The deflected rule's precondition ``theta_c > pi / c`` (section 3.3)."""
        return angle_between(f_rep, f_att) > np.pi / self.s.c

    def _look_ahead(
        self, X: np.ndarray, goals: np.ndarray, uavs: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Follow each UAV's own field ([`FieldPlanner.own_field`][]) ahead of it in steps of
        ``step``, up to ``lookahead`` units; a UAV is heading into a trap when its path stalls
        (moves less than a step over four) inside a zone, away from its target, where the
        escape rule applies. A path that reaches its target or leaves every zone is clear.
        Returns the verdicts and the forces where each path ended."""
        s = self.s
        P = X.copy()
        history = [P.copy()]
        trapped = np.zeros(X.shape[0], dtype=bool)
        live = np.arange(X.shape[0])
        f_att = np.zeros_like(X)
        f_rep = np.zeros_like(X)
        for _ in range(int(np.ceil(s.lookahead / s.step))):
            if live.size == 0:
                break
            att, rep, zone = self.planner.own_field(P[live], goals[live], uavs[live])
            f_att[live], f_rep[live] = att, rep
            away = np.linalg.norm(P[live] - goals[live], axis=1) > s.goal_margin
            force = att + rep
            norm = np.linalg.norm(force, axis=1, keepdims=True)
            P[live] += s.step * np.divide(force, norm, out=np.zeros_like(force), where=norm > 0)
            history.append(P.copy())
            stalled = np.zeros(live.size, dtype=bool)
            if len(history) > 4:
                stalled = np.linalg.norm(P[live] - history[-5][live], axis=1) < s.step
            hit = stalled & zone & away
            if self.deflected:
                hit &= self._deflectable(att, rep)
            trapped[live[hit]] = True
            live = live[~stalled & zone & away]
        return trapped, f_att, f_rep

    def _escaped(
        self, X: np.ndarray, trap: np.ndarray, a: np.ndarray, goals: np.ndarray
    ) -> np.ndarray:
        """The escape test at positions ``X`` of escapes that began at ``trap`` along ``a``."""
        s = self.s
        r = X - trap
        far = np.linalg.norm(r, axis=1) >= s.min_distance
        if s.escape_test == "angle":
            return far & (angle_between(r, a) >= self.theta0) if self.deflected else far
        # "sight": the way to the target is open, so the field will not lead back in
        return far & self._path_clear(X, goals)

    def _trace(
        self,
        X: np.ndarray,
        a: np.ndarray,
        b: np.ndarray,
        theta: np.ndarray,
        phi_cap: np.ndarray,
        goals: np.ndarray,
        phi0: np.ndarray,
    ) -> np.ndarray:
        """Path length of deterministic escape arcs, ``inf`` where one gets stuck or runs
        past ``max_length`` before the escape test passes.

        Each arc starts turned ``phi0`` from ``a`` and turns by ``theta`` per ``step`` toward
        ``b``, up to ``phi_cap``, sliding along walls as the flight does; no annealing, no
        repulsion. Comparing the arcs of both senses picks the shorter way round (the aim of
        the paper's Fig. 7).
        """
        s = self.s
        trap = X.copy()
        length = np.full(X.shape[0], np.inf)
        phi = phi0.copy()
        live = np.arange(X.shape[0])
        for k in range(1, int(np.ceil(s.max_length / s.step)) + 1):
            phi[live] = np.minimum(phi[live] + theta[live], phi_cap[live])
            p = phi[live, None]
            here = X[live]
            heading, clear = self._steer(here, np.cos(p) * a[live] + np.sin(p) * b[live])
            X[live[clear]] = here[clear] + s.step * heading[clear]
            live = live[clear]
            done = self._escaped(X[live], trap[live], a[live], goals[live])
            length[live[done]] = k * s.step
            live = live[~done]
            if live.size == 0:
                break
        return length

    def _steer(self, X: np.ndarray, heading: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Headings whose step ahead is blocked turned along the wall (with ``slide``), and
        whether the step ``step`` ahead along each resulting heading is clear."""
        s = self.s
        clear = self._path_clear(X, X + s.step * heading)
        if s.slide and not clear.all():
            blocked = np.flatnonzero(~clear)
            heading = heading.copy()
            heading[blocked] = self._slide(X[blocked], heading[blocked])
            clear[blocked] = self._path_clear(X[blocked], X[blocked] + s.step * heading[blocked])
        return heading, clear

    def _slide(self, X: np.ndarray, heading: np.ndarray) -> np.ndarray:
        """Headings with the part into the nearest obstacle's surface removed, renormalised."""
        _, rho, nearest = self.planner.world.nearest(X)
        normal = (X - nearest) / np.maximum(rho, 1e-12)[:, None]
        inward = np.minimum(np.einsum("pd,pd->p", heading, normal), 0.0)
        along = heading - inward[:, None] * normal
        norm = np.linalg.norm(along, axis=1, keepdims=True)
        return np.divide(along, norm, out=np.zeros_like(along), where=norm > 0)

    def _iterate(self, X: np.ndarray, idx: np.ndarray) -> None:
        """One Metropolis iteration (eqs. 20-21) for the UAVs ``idx``: the candidate heading
        ``step`` ahead is taken or refused, and the temperature cools."""
        s = self.s
        heading, theta = self._candidates(X, idx)
        heading, clear = self._steer(X[idx], heading)
        trial = X.copy()
        trial[idx] = X[idx] + s.step * heading
        energy = self.planner.potential
        part = s.energy if self.deflected else "total"  # plain SA anneals on U itself
        gain = energy(trial, part)[idx] - energy(X, part)[idx]
        u = self.planner.rng.random(idx.size)
        with np.errstate(over="ignore"):
            metropolis = (gain <= 0) | (u < np.exp(-np.maximum(gain, 0.0) / self.temperature[idx]))
        accept = clear & metropolis
        self.phi[idx] += np.where(accept, theta, 0.0)
        self.heading[idx] = np.where(accept[:, None], heading, self.heading[idx])
        self.accepted[idx] += accept
        self.iterations[idx] += 1
        self.temperature[idx] *= s.beta

    def _fly(
        self, X: np.ndarray, idx: np.ndarray, repulsion: np.ndarray, others: np.ndarray | None
    ) -> np.ndarray:
        """Velocities of the escaping UAVs: the controller applied to ``F_e`` (eq. 23), plus
        the local repulsion with ``with_repulsion`` and the separation from the other UAVs;
        a heading into a wall slides along it."""
        heading, _ = self._steer(X[idx], self.heading[idx])
        force = self.magnitude[idx, None] * heading
        if self.s.with_repulsion:
            force = force + repulsion[idx]
        if others is not None:
            force = force + others[idx]
        p = self.planner
        if p.controller.mode == "cruise":  # an escape flies at the speed bound
            a_max = None if p.a_max is None else p.a_max[idx]
            return p.controller.cruise(force, np.full(idx.size, np.inf), p.v_max[idx], a_max)
        return p.controller(force, p.gamma[idx])

    def _finish(self, t: float, idx: np.ndarray, outcome: str) -> None:
        for i in idx:
            event = self.planner.events[self.event[i]]
            event.update(
                t_end=t,
                outcome=outcome,
                iterations=int(self.iterations[i]),
                accepted=int(self.accepted[i]),
                path=float(self.flown[i]),
            )
        self.active[idx] = False
        self.detector.forget(idx)
        self.planner.restart_smoothing(idx)

    def update(
        self, t: float, X: np.ndarray, field: Field, u: np.ndarray, others: np.ndarray | None
    ) -> np.ndarray:
        """Velocities with the escaping UAVs' rows replaced by their escape flight; ``others``
        is the separation force from the other UAVs (``None`` without separation), which an
        escaping UAV keeps obeying."""
        s = self.s
        with np.errstate(invalid="ignore"):  # nan until the window has filled
            stalled = self.detector.push(X) < s.stall_distance
        self.flown[self.active] += np.linalg.norm(X - self.last, axis=1)[self.active]
        self.last = X.copy()
        if s.follow == "trail":
            self._track(X)
        idx = np.flatnonzero(self.active)
        if idx.size:
            escaped = self._escaped(X[idx], self.trap[idx], self.a[idx], field.goals[idx])
            gave_up = ~escaped & (
                stalled[idx]  # held against a wall for a window
                | (self.temperature[idx] < s.t_min)
                | (self.iterations[idx] >= s.max_iterations)
                | (self.flown[idx] >= s.max_length)
            )
            if escaped.any():
                # An escape whose test passes nearer the trap than a stall's distance has not
                # left it: "caught", a failure, whatever the test says.
                left = np.linalg.norm(X[idx] - self.trap[idx], axis=1) >= s.stall_distance
                self._finish(t, idx[escaped & left], "escaped")
                self._finish(t, idx[escaped & ~left], "caught")
            if gave_up.any():
                self._finish(t, idx[gave_up], "failed")
        rho_g = np.linalg.norm(X - field.goals, axis=1)
        free = ~self.active & (self.attempts < s.max_attempts)
        trapped = stalled & field.in_zone & (rho_g > s.goal_margin) & free
        if self.deflected:  # the rule needs theta_c > pi / c (section 3.3)
            trapped &= self._deflectable(field.attraction, field.repulsion)
        new = np.flatnonzero(trapped)
        if new.size:
            self._start(t, X, new, field.attraction[new], field.repulsion[new], field.goals[new])
        if s.detection == "lookahead" and self.detector.count % self.lookahead_every == 0:
            # The leader only: a follower's target moves with the leader, so a trap
            # predicted for it comes and goes (docs/escape.md).
            probe = np.flatnonzero(free & ~trapped & field.in_zone & (rho_g > s.goal_margin))
            probe = probe[probe == 0]
            if probe.size:
                ahead, f_att, f_rep = self._look_ahead(X[probe], field.goals[probe], probe)
                if ahead.any():
                    # Directions from the predicted trap; the speed from where the UAV is
                    # (the repulsion at a predicted stall, close to a wall, can be any size).
                    new = probe[ahead]
                    pull = np.linalg.norm(field.attraction[new], axis=1)
                    self._start(t, X, new, f_att[ahead], f_rep[ahead], field.goals[new], pull)
        idx = np.flatnonzero(self.active)
        if idx.size == 0:
            return u
        if s.step_mode == "controller":  # as printed: one iteration per Euler step
            self._iterate(X, idx)
        else:  # one iteration per `step` of path flown, the first at the start
            due = idx[(self.flown[idx] >= s.step * self.iterations[idx])]
            while due.size:
                self._iterate(X, due)
                due = due[self.flown[due] >= s.step * self.iterations[due]]
        u = u.copy()
        u[idx] = self._fly(X, idx, field.repulsion, others)
        return u


def _sense_name(sense: float, d: int, deflected: bool) -> str | None:
    if not deflected:
        return None
    if d == 3:
        return "plane"
    return "ccw" if sense > 0 else "cw"


def escape_counts(events: list[dict[str, Any]]) -> tuple[int, int]:
    """Number of escapes, and how many of them did not end in ``escaped``."""
    escapes = [e for e in events if e.get("kind") == "escape"]
    return len(escapes), sum(e["outcome"] != "escaped" for e in escapes)
