"""Escaping local minima (paper section 3.3): detection, plain and deflected simulated annealing.

A UAV is **trapped** when it is inside some obstacle's influence zone, farther than
``goal_margin`` from its target, and has moved less than ``stall_distance`` over the last
``window`` seconds (for the deflected escape also ``theta_c > pi / c``). It then runs an
annealing loop, one iteration per simulation step, until it has escaped or the loop gives up;
meanwhile the other UAVs fly on (followers' targets keep following the leader).

Each iteration proposes a candidate ``X_n``, rejects it outright if the straight path to it
comes within ``clearance`` of an obstacle, and otherwise accepts it by the Metropolis rule
(eq. 20) on the chosen energy; the temperature cools geometrically, ``T <- beta T`` (eq. 21).

``random`` (planner ``sa-apf``)
    ``X_n = X + step * e``, ``e`` a uniformly random unit vector; the energy is the total
    potential ``U``, as in the SA-APF literature.
``deflected`` (planner ``dsa-aapf``, eqs. 22-23)
    ``F_e`` starts as ``F_rep(t_s)`` and turns, on every accepted move, by
    ``theta ~ U(0, theta_max]`` toward ``F_att`` the short way round, ``theta_max =
    theta_c - pi / c`` capped at ``max_rotation``. The candidate follows ``F_e`` (plus the
    local repulsion with ``with_repulsion``), sliding along a wall that blocks it (``slide``).

Escaped: ``min_distance`` from the trap and either the way to the target clear
(``escape_test: sight``) or, as printed, the angle between ``X - X_trap`` and ``F_e(t_s)`` at
least ``theta0`` (``escape_test: angle``). Rotation sense in 2D: clockwise when
``cross(F_att, F_att - F_rep) < 0``; ``direction_rule: angles`` is the paper's literal polar
angle comparison, which goes wrong across +-pi. In 3D the force turns in the plane of ``F_rep``
and ``F_att``.

``docs/escape.md`` gives every parameter's default, the literal reading of each, and why they
differ.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from swarmfield.planners import Field, Planner
    from swarmfield.scenario import EscapeSpec

#: Rotation cap (degrees) used where the paper's interval ``(0, theta_c - pi/c]`` is empty
#: and no ``max_rotation`` is set.
FALLBACK_ROTATION_DEG = 10.0
#: Points checked along a candidate's path per unit of ``clearance``.
_PATH_SAMPLES_PER_CLEARANCE = 2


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
    if rule == "cross":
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
    In 2D the sense comes from :func:`rotation_sense` (``b = sense * perp(a)``, so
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
    one that slows down but keeps going does not.
    """

    def __init__(self, n: int, d: int, window_steps: int) -> None:
        self.history = np.full((2 * max(1, window_steps // 2), n, d), np.nan)
        self.count = 0

    def push(self, X: np.ndarray) -> np.ndarray:
        """Record ``X``; return each UAV's net movement over the window (``nan`` until full)."""
        size = self.history.shape[0]
        self.history[self.count % size] = X
        self.count += 1
        order = (self.count + np.arange(size)) % size  # oldest first
        half = size // 2
        older = self.history[order[:half]].mean(axis=0)
        newer = self.history[order[half:]].mean(axis=0)
        # The half means are half a window apart: double to get the window's movement.
        return 2.0 * np.linalg.norm(newer - older, axis=1)

    def forget(self, uavs: np.ndarray) -> None:
        """Start the window afresh for these UAVs."""
        self.history[:, uavs] = np.nan


class Escape:
    """Escape state of every UAV of one run, driven by a planner's :meth:`~Planner.step`.

    Parameters
    ----------
    planner
        The planner whose potential is the annealing energy.
    settings
        ``planner.escape`` of the scenario (angles in degrees).
    deflected
        ``True`` for the deflected escape of eqs. 22-23, ``False`` for plain SA.
    """

    def __init__(self, planner: Planner, settings: EscapeSpec, deflected: bool) -> None:
        self.planner = planner
        self.s = settings
        self.theta0 = np.radians(settings.theta0)
        self.max_rotation = (
            None if settings.max_rotation is None else np.radians(settings.max_rotation)
        )
        self.deflected = deflected
        sc = planner.scenario
        n, d = sc.n, sc.dim
        self.dt = sc.sim.dt
        self.detector = StallDetector(n, d, max(2, round(settings.window / self.dt)))
        self.active = np.zeros(n, dtype=bool)
        self.attempts = np.zeros(n, dtype=int)
        self.trap = np.zeros((n, d))
        self.a = np.zeros((n, d))
        self.b = np.zeros((n, d))
        self.phi = np.zeros(n)
        self.theta_max = np.zeros(n)
        self.magnitude = np.zeros(n)
        self.temperature = np.zeros(n)
        self.iterations = np.zeros(n, dtype=int)
        self.accepted = np.zeros(n, dtype=int)
        self.event = np.full(n, -1)

    def suspended(self) -> np.ndarray | None:
        """UAVs whose communication links are cut while they escape (``suspend_links``), or
        ``None`` when no link is cut."""
        if not self.s.suspend_links or not self.active.any():
            return None
        return self.active

    # -- detection ------------------------------------------------------------------------
    def _start(self, t: float, X: np.ndarray, field: Field, new: np.ndarray) -> None:
        s = self.s
        f_att, f_rep = field.attraction[new], field.repulsion[new]
        self.active[new] = True
        self.attempts[new] += 1
        self.trap[new] = X[new]
        self.temperature[new] = s.t0
        self.iterations[new] = 0
        self.accepted[new] = 0
        self.phi[new] = 0.0
        self.magnitude[new] = np.linalg.norm(f_rep, axis=1)
        sense = np.zeros(new.size)
        if self.deflected:
            self.a[new], self.b[new], sense = rotation_basis(f_att, f_rep, s.direction_rule)
            theta_c = angle_between(f_rep, f_att)
            room = theta_c - np.pi / s.c
            # Where theta_c <= pi / c the paper's interval is empty; fall back on the cap.
            cap = np.inf if self.max_rotation is None else self.max_rotation
            fallback = np.radians(FALLBACK_ROTATION_DEG) if cap == np.inf else cap
            self.theta_max[new] = np.where(room > 0, np.minimum(room, cap), fallback)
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
                    "trap": X[i].tolist(),
                    "outcome": "unfinished",
                    "iterations": 0,
                    "accepted": 0,
                }
            )

    # -- one annealing iteration for every escaping UAV -------------------------------------
    def _candidates(
        self, X: np.ndarray, idx: np.ndarray, repulsion: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        s = self.s
        rng = self.planner.rng
        if self.deflected:
            theta = self.theta_max[idx] * (1.0 - rng.random(idx.size))  # in (0, theta_max]
            phi = self.phi[idx] + theta
            direction = np.cos(phi)[:, None] * self.a[idx] + np.sin(phi)[:, None] * self.b[idx]
            if s.with_repulsion:
                direction = self.magnitude[idx, None] * direction + repulsion[idx]
                direction /= np.maximum(np.linalg.norm(direction, axis=1, keepdims=True), 1e-300)
        else:
            theta = np.zeros(idx.size)
            direction = rng.normal(size=(idx.size, X.shape[1]))
            direction /= np.linalg.norm(direction, axis=1, keepdims=True)
        if s.step_mode == "fixed":
            move = s.step * direction
        else:  # the paper's literal step: the controller applied to F_e
            force = self.magnitude[idx, None] * direction
            move = self.dt * self.planner.controller(force, self.planner.gamma[idx])
        return X[idx] + move, theta

    def _path_clear(self, start: np.ndarray, end: np.ndarray) -> np.ndarray:
        """Whether the straight paths stay ``clearance`` away from every obstacle."""
        world = self.planner.world
        if world.n_obstacles == 0:
            return np.ones(start.shape[0], dtype=bool)
        length = np.linalg.norm(end - start, axis=1).max(initial=0.0)
        count = max(2, int(np.ceil(length * _PATH_SAMPLES_PER_CLEARANCE / self.s.clearance)) + 1)
        f = np.linspace(0.0, 1.0, count)[1:]
        points = start[:, None, :] + f[None, :, None] * (end - start)[:, None, :]
        dist = world.signed_distance(points.reshape(-1, start.shape[1])).min(axis=1)
        return (dist.reshape(start.shape[0], -1) > self.s.clearance).all(axis=1)

    def _slide(self, X: np.ndarray, idx: np.ndarray, cand: np.ndarray) -> np.ndarray:
        """Candidates whose path is blocked, turned along the nearest obstacle's surface."""
        start = X[idx]
        move = cand - start
        _, rho, nearest = self.planner.world.nearest(start)
        normal = (start - nearest) / np.maximum(rho, 1e-12)[:, None]
        inward = np.minimum(np.einsum("pd,pd->p", move, normal), 0.0)
        along = move - inward[:, None] * normal
        norm = np.linalg.norm(along, axis=1, keepdims=True)
        length = np.linalg.norm(move, axis=1, keepdims=True)
        return start + np.divide(along * length, norm, out=np.zeros_like(along), where=norm > 0)

    def _iterate(self, X: np.ndarray, idx: np.ndarray, repulsion: np.ndarray) -> np.ndarray:
        """One Metropolis iteration (eqs. 20-21) for the UAVs ``idx``; their new positions."""
        s = self.s
        cand, theta = self._candidates(X, idx, repulsion)
        clear = self._path_clear(X[idx], cand)
        if s.slide and not clear.all():
            blocked = np.flatnonzero(~clear)
            cand[blocked] = self._slide(X, idx[blocked], cand[blocked])
            theta[blocked] = 0.0  # a slide along a wall does not turn F_e
            clear[blocked] = self._path_clear(X[idx[blocked]], cand[blocked])
        trial = X.copy()
        trial[idx] = cand
        energy = self.planner.potential
        part = s.energy if self.deflected else "total"  # plain SA anneals on U itself
        gain = energy(trial, part)[idx] - energy(X, part)[idx]
        temp = self.temperature[idx]
        u = self.planner.rng.random(idx.size)
        with np.errstate(over="ignore"):
            metropolis = (gain <= 0) | (u < np.exp(-np.maximum(gain, 0.0) / temp))
        accept = clear & metropolis
        self.phi[idx] += np.where(accept, theta, 0.0)
        self.accepted[idx] += accept
        self.iterations[idx] += 1
        self.temperature[idx] *= s.beta
        return np.where(accept[:, None], cand, X[idx])

    def _finish(self, t: float, idx: np.ndarray, outcome: str) -> None:
        for i in idx:
            event = self.planner.events[self.event[i]]
            event.update(
                t_end=t,
                outcome=outcome,
                iterations=int(self.iterations[i]),
                accepted=int(self.accepted[i]),
            )
        self.active[idx] = False
        self.detector.forget(idx)
        self.planner.restart_smoothing(idx)

    def update(self, t: float, X: np.ndarray, field: Field, u: np.ndarray) -> np.ndarray:
        """Velocities with the escaping UAVs' rows replaced by their annealing moves."""
        s = self.s
        moved = self.detector.push(X)
        rho_g = np.linalg.norm(X - field.goals, axis=1)
        with np.errstate(invalid="ignore"):
            stalled = moved < s.stall_distance
        trapped = stalled & field.in_zone & (rho_g > s.goal_margin)
        if self.deflected:  # the rule needs theta_c > pi / c (section 3.3)
            theta_c = angle_between(field.repulsion, field.attraction)
            trapped &= theta_c > np.pi / s.c
        new = np.flatnonzero(trapped & ~self.active & (self.attempts < s.max_attempts))
        if new.size:
            self._start(t, X, field, new)
        idx = np.flatnonzero(self.active)
        if idx.size == 0:
            return u
        new_pos = self._iterate(X, idx, field.repulsion)
        u = u.copy()
        u[idx] = (new_pos - X[idx]) / self.dt
        r = new_pos - self.trap[idx]
        far = np.linalg.norm(r, axis=1) >= s.min_distance
        if s.escape_test == "angle" and self.deflected:
            escaped = far & (angle_between(r, self.a[idx]) >= self.theta0)
        elif s.escape_test == "angle":
            escaped = far
        else:  # "sight": the way to the target is open, so the field will not lead back in
            escaped = far & self._path_clear(new_pos, field.goals[idx])
        gave_up = ~escaped & (
            (self.temperature[idx] < s.t_min) | (self.iterations[idx] >= s.max_iterations)
        )
        if escaped.any():
            self._finish(t + self.dt, idx[escaped], "escaped")
        if gave_up.any():
            self._finish(t + self.dt, idx[gave_up], "failed")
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
