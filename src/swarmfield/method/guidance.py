"""``planner.guidance``: the leader follows the shortest route to the goal, and the followers
file through gaps the formation does not fit. Not in the paper.

The route ([`plan`][]) is the shortest obstacle-free path from the leader to its goal round
the obstacles grown by the largest body radius and ``margin`` ([`margin`][])
([`swarmfield.model.routes.route`][]: the visibility graph in 2D, a grid search in 3D). Where
the formation has followers, the route round the obstacles grown by the formation's radius
(the largest ``|D_i|``) as well is taken when it is at most ``detour`` times as long: the
formation fits everywhere along it. Otherwise the narrow route is flown and its stretches
where the formation does not fit even squeezed (a route point's clearance less than the body
radius, ``margin`` and `SQUEEZE` of the formation's radius: the consensus term and the
separation let a formation close up that far) are the *column sections*.

Each step ([`guide`][]) the leader's progress ``s`` along the route is the arc length of the
nearest route point within ``2 lookahead`` ahead of the last progress (it never goes back),
and its target ``X_g1`` is the route point ``lookahead`` further on (the goal, at the end): a
sub-goal that moves ahead of it, so the attraction keeps pulling along the route, not
straight at the goal. While the leader is within a column section (entered ``pre`` before
it, left once the last follower is past it, and never within ``lookahead`` of the route's
end), the followers re-slot into a column behind it on the route: follower of rank ``r``
(ranked by ``|D_i|``, nearest first) takes the route point ``r spacing`` behind ``s`` (while
it is further back along the route than ``lookahead``, the point ``lookahead`` beyond its own
nearest route point: it follows the route to its place), as the offset ``D_i = X_1 - that
point``, so the targets (eq. 2) and the consensus term (eq. 13) both
see the column; outside, the offsets are the formation's again and the followers re-form. A
follower whose straight way to its slot ``X_1 - D_i`` comes closer to an obstacle than the
largest body radius (tested every `HIDE_PERIOD` seconds) follows the route from its own
nearest point, ``lookahead`` ahead, until it sees its slot.

On a route the annealing escape rests (the route is the way out), and, with the safety filter
on (``planner.safety``) in a world whose obstacles stand still, the obstacle repulsion is left
out of the resultant: the route goes round the obstacles and the filter keeps every body
clear, while a repulsion pointing back at a gap's mouth would hold the formation in front of
it (the narrow-passage minimum of potential fields). The field that remains is the attraction
to the sub-goal, the consensus term and the UAV-UAV separation. Without the filter the
repulsion stays (it is then all that keeps the bodies off the obstacles), and so it does
where obstacles move: the route is planned round them as they stand, and the repulsion is
what turns a UAV away from one coming at it early enough for the filter's braking to
suffice.

The route is planned again, from the leader's position with the obstacles where they are then
(moving ones where they are and where they will be over the next `SWEEP` seconds,
[`planning_world`][]), when the leader has not progressed ``progress`` along it
for ``window`` seconds, and, in worlds whose obstacles move, when a route point within ``2
lookahead`` ahead comes closer to an obstacle than the largest body radius (at most once every
`BLOCKED_EVERY` of the window). Without a route (none exists, or the start is cut off), the
targets are the formation's and the paper's escape is what remains.

The step functions are plain loops over arrays, compiled as they are by the compiled engine
(`GUIDE`), so both engines guide alike.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from swarmfield.model.geometry import World
from swarmfield.model.routes import route

if TYPE_CHECKING:
    from swarmfield.model.scenario import Scenario

#: Float settings of a guide (``gp``): lookahead, column spacing, the stall window in steps,
#: the progress that resets it, the column's lead-in and run-out, the blocked test's pause
#: in steps, whether to test for blocking (1.0) or not, and the steps between two tests of
#: which followers' slots are hidden.
(LOOKAHEAD, SPACING, WINDOW, PROGRESS, PRE, POST, BLOCKED_PAUSE, TEST_BLOCKED,
 HIDE_EVERY) = range(9)  # fmt: skip
#: Seconds between two tests of which followers cannot see their slots.
HIDE_PERIOD = 0.1
#: State of a guide (``gs``): progress ``s``, progress at the last mark and its step, the
#: step of the last blocked test that replanned, and whether the column is on.
S, MARK, MARK_STEP, LAST_BLOCKED, COLUMN = range(5)
#: Codes [`guide`][] returns.
KEEP, REPLAN = 0, 1
#: Route points the blocked test samples within ``2 lookahead`` ahead.
BLOCKED_SAMPLES = 16
#: The blocked test replans at most once in this fraction of the stall window.
BLOCKED_EVERY = 0.25
#: Seconds ahead over which a route is planned round where moving obstacles will be, and the
#: number of times sampled over it (besides the present).
SWEEP, SWEEP_SAMPLES = 1.0, 4
#: The formation squeezes (its consensus and separation give way) to this share of its radius
#: before its followers file into a column.
SQUEEZE = 0.5
#: The default route margin with the safety filter on (scene units), and its share of ``rho0``
#: without it ([`margin`][]).
FILTERED_MARGIN, UNFILTERED_MARGIN = 0.1, 1.0 / 3.0
#: Spacing of the samples that find the column sections, in units of the largest body radius.
SECTION_STEP = 1.0


def point_at(P: np.ndarray, S_: np.ndarray, s: float, out: np.ndarray) -> None:
    """The route point at arc length ``s`` (clamped to the route) into ``out``; ``P`` is the
    ``(m, d)`` route, ``S_`` its ``(m,)`` cumulative arc lengths."""
    m, d = P.shape
    if s <= 0.0 or m == 1:
        for a in range(d):
            out[a] = P[0, a]
        return
    if s >= S_[m - 1]:
        for a in range(d):
            out[a] = P[m - 1, a]
        return
    j = 0
    while S_[j + 1] < s:
        j += 1
    span = S_[j + 1] - S_[j]
    w = 0.0 if span <= 0.0 else (s - S_[j]) / span
    for a in range(d):
        out[a] = P[j, a] + w * (P[j + 1, a] - P[j, a])


def nearest_along(P: np.ndarray, S_: np.ndarray, x: np.ndarray, lo: float, hi: float) -> float:
    """Arc length of the route point nearest ``x`` among those with arc length in
    ``[lo, hi]`` (the first of equals)."""
    m, d = P.shape
    best, best_s = np.inf, lo
    for j in range(m - 1):
        if S_[j + 1] < lo or S_[j] > hi:
            continue
        span = S_[j + 1] - S_[j]
        w = 0.0
        if span > 0.0:
            dot = 0.0
            for a in range(d):
                dot += (x[a] - P[j, a]) * (P[j + 1, a] - P[j, a])
            w = dot / (span * span)
        s = min(max(S_[j] + w * span, lo, S_[j]), hi, S_[j + 1])
        w = 0.0 if span <= 0.0 else (s - S_[j]) / span
        dist = 0.0
        for a in range(d):
            dist += (x[a] - (P[j, a] + w * (P[j + 1, a] - P[j, a]))) ** 2
        if dist < best:
            best, best_s = dist, s
    return best_s


def guide(
    k: int,
    X: np.ndarray,
    offsets: np.ndarray,
    P: np.ndarray,
    S_: np.ndarray,
    sections: np.ndarray,
    ranks: np.ndarray,
    hidden: np.ndarray,
    gp: np.ndarray,
    gs: np.ndarray,
    goal_out: np.ndarray,
    offsets_out: np.ndarray,
) -> int:
    """One step of guidance at step ``k``: the leader's progress into ``gs``, its target into
    ``goal_out``, the offsets of the step (the formation's, or the column's) into
    ``offsets_out`` (the column's for every follower in a column section, and for each follower
    flagged in ``hidden`` elsewhere: in a column its place ``r spacing`` behind the leader's
    progress, or, while it is further back than ``lookahead`` along the route, the route point
    ``lookahead`` beyond its own nearest one, so that it follows the route round corners
    instead of cutting them; a hidden follower outside a column follows the route so, up to
    its end, until it sees its slot); returns `REPLAN` when the leader has stalled on the
    route (its mark is then reset), else `KEEP`."""
    n, d = X.shape
    m = P.shape[0]
    end = S_[m - 1]
    look = gp[LOOKAHEAD]
    s = max(gs[S], nearest_along(P, S_, X[0], gs[S], gs[S] + 2.0 * look))
    gs[S] = s
    point_at(P, S_, s + look, goal_out)
    on = False
    if end - s > look:
        for c in range(sections.shape[0]):
            if sections[c, 0] - gp[PRE] <= s <= sections[c, 1] + gp[POST]:
                on = True
    gs[COLUMN] = 1.0 if on else 0.0
    for i in range(n):
        for a in range(d):
            offsets_out[i, a] = offsets[i, a]
    for i in range(1, n):
        if on or hidden[i]:
            place = s - ranks[i] * gp[SPACING] if on else end
            own = nearest_along(P, S_, X[i], 0.0, max(place, 0.0))
            point_at(P, S_, min(own + look, place), offsets_out[i])
            for a in range(d):
                offsets_out[i, a] = X[0, a] - offsets_out[i, a]
    if s > gs[MARK] + gp[PROGRESS]:
        gs[MARK] = s
        gs[MARK_STEP] = k
    elif k - gs[MARK_STEP] >= gp[WINDOW] and end - s > look:
        gs[MARK] = s
        gs[MARK_STEP] = k
        return REPLAN
    return KEEP


def blocked_samples(P: np.ndarray, S_: np.ndarray, gp: np.ndarray, gs: np.ndarray,
                    out: np.ndarray) -> None:  # fmt: skip
    """The `BLOCKED_SAMPLES` route points the blocked test measures, evenly from the
    progress ``s`` to ``2 lookahead`` ahead, into ``out`` (``(BLOCKED_SAMPLES, d)``)."""
    for q in range(out.shape[0]):
        point_at(P, S_, gs[S] + 2.0 * gp[LOOKAHEAD] * (q + 1) / out.shape[0], out[q])


def blocked_due(k: int, gp: np.ndarray, gs: np.ndarray) -> bool:
    """Whether the blocked test runs at step ``k`` (moving worlds, not within its pause)."""
    return gp[TEST_BLOCKED] > 0 and k - gs[LAST_BLOCKED] >= gp[BLOCKED_PAUSE]


#: The step functions the compiled engine compiles as they are.
GUIDE = (point_at, nearest_along, guide, blocked_samples, blocked_due)


@dataclass
class Route:
    """A planned route and what [`guide`][] reads: the points ``P`` ``(m, d)`` from the
    leader's position to its goal, their arc lengths ``S`` ``(m,)``, the column sections
    ``(c, 2)`` (start and end arc lengths) and the settings ``gp``; ``gs`` is the state."""

    P: np.ndarray
    S: np.ndarray
    sections: np.ndarray
    gp: np.ndarray
    gs: np.ndarray

    @property
    def length(self) -> float:
        """The route's length."""
        return float(self.S[-1])


def ranks(offsets: np.ndarray) -> np.ndarray:
    """Each UAV's place in the column, ``(n,)``: 0 for the leader, then the followers by
    ``|D_i|`` (nearest first, ties by index)."""
    order = np.lexsort((np.arange(offsets.shape[0]), np.linalg.norm(offsets, axis=1)))
    out = np.empty(offsets.shape[0], dtype=np.int64)
    out[order] = np.arange(offsets.shape[0])
    out[0] = 0
    return out


def formation_radius(offsets: np.ndarray) -> float:
    """The largest ``|D_i|``: how far the formation reaches from its leader."""
    return float(np.linalg.norm(offsets, axis=1).max()) if offsets.shape[0] > 1 else 0.0


def margin(scenario: Scenario) -> float:
    """How far the route keeps from the obstacles beyond the largest body: ``margin``, or by
    default 0.1 with the safety filter on and `UNFILTERED_MARGIN` of ``rho0`` without it
    (the repulsion then stays in the field, and pushes a UAV off a route that grazes the
    obstacles, into the local minima the route is there to avoid)."""
    spec, p = scenario.planner.guidance, scenario.planner
    assert spec is not None
    if spec.margin is not None:
        return spec.margin
    return FILTERED_MARGIN if p.safety is not None else UNFILTERED_MARGIN * float(p.rho0)


def settings(scenario: Scenario) -> np.ndarray:
    """The float settings ``gp`` of ``scenario``'s guidance (see the constants)."""
    spec, sim = scenario.planner.guidance, scenario.sim
    assert spec is not None
    n = scenario.n
    reach = formation_radius(scenario.formation_model.offsets)
    spacing = spec.spacing
    if spacing is None:
        sep = scenario.planner.separation
        gap = max(2.0 * margin(scenario), 0.0 if sep is None else sep.radius)
        spacing = 2.0 * float(scenario.radius.max()) + gap
    window = round(spec.window / sim.dt)
    gp = np.zeros(9)
    gp[LOOKAHEAD] = spec.lookahead
    gp[SPACING] = spacing
    gp[WINDOW] = window
    gp[PROGRESS] = spec.progress
    gp[PRE] = reach + spec.lookahead
    gp[POST] = (n - 1) * spacing + reach
    gp[BLOCKED_PAUSE] = max(1, round(BLOCKED_EVERY * window))
    gp[TEST_BLOCKED] = 1.0 if scenario.world.moving else 0.0
    gp[HIDE_EVERY] = max(1, round(HIDE_PERIOD / sim.dt))
    return gp


def planning_world(world: World, t: float) -> World:
    """The obstacles a route planned at time ``t`` goes round: where they are at ``t`` and,
    for those that move, where they will be at each of `SWEEP_SAMPLES` times over the next
    `SWEEP` seconds, so that a route round a moving obstacle passes behind it rather than
    ahead along its way."""
    if not world.moving:
        return world
    times = t + SWEEP * np.arange(SWEEP_SAMPLES + 1) / SWEEP_SAMPLES
    snapshots = [world.translated(world.motion.displacement(float(u))) for u in times]
    return World([shape for w in snapshots for shape in w.shapes], world.dim)


def plan(scenario: Scenario, t: float, start: np.ndarray, k: int) -> Route | None:
    """The route from ``start`` to the leader's goal round the obstacles of
    [`planning_world`][] at time ``t``, with its column sections, and a fresh state at step
    ``k``; ``None`` without one."""
    spec = scenario.planner.guidance
    assert spec is not None
    world = planning_world(scenario.world, t)
    goal = scenario.formation_model.goal
    body = float(scenario.radius.max())
    narrow = body + margin(scenario)
    P = route(world, start, goal, narrow)
    if P is None:
        return None
    reach = formation_radius(scenario.formation_model.offsets)
    wide_margin = narrow + reach
    if reach > 0 and world.n_obstacles > 0:
        wide = route(world, start, goal, wide_margin)
        if wide is not None and _length(wide) <= spec.detour * _length(P):
            P = wide
    S_ = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))])
    sections = np.zeros((0, 2))
    if reach > 0 and world.n_obstacles > 0 and S_[-1] > 0:
        step = SECTION_STEP * max(body, 0.05)
        arc = np.linspace(0.0, S_[-1], max(2, int(np.ceil(S_[-1] / step)) + 1))
        points = np.empty((arc.size, P.shape[1]))
        for q, s in enumerate(arc):
            point_at(P, S_, float(s), points[q])
        tight = world.clearance(points) < narrow + SQUEEZE * reach - 1e-9
        sections = _runs(arc, tight)
    gs = np.array([0.0, 0.0, float(k), -np.inf, 0.0])
    return Route(np.ascontiguousarray(P), S_, sections, settings(scenario), gs)


def _length(P: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(P, axis=0), axis=1).sum())


def _runs(arc: np.ndarray, flag: np.ndarray) -> np.ndarray:
    """The ``(c, 2)`` arc-length intervals where ``flag`` holds, each from its first flagged
    sample to its last."""
    edges = np.diff(np.concatenate([[0], flag.astype(np.int8), [0]]))
    first, last = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    return np.stack([arc[first], arc[last]], axis=1) if first.size else np.zeros((0, 2))


class Guide:
    """The numpy engine's guidance for one run: the route, replanned as the module docstring
    says; [`update`][] gives each step's leader target and offsets."""

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.events: list[dict] = []
        self.formation = scenario.formation_model
        self.ranks = ranks(self.formation.offsets)
        self.radius = float(scenario.radius.max())
        self.route: Route | None = None
        self.planned = False
        self.goal = self.formation.goal.copy()
        self.offsets = self.formation.offsets.copy()
        self._samples = np.empty((BLOCKED_SAMPLES, scenario.dim))
        self.hidden = np.zeros(scenario.n, dtype=np.bool_)

    def replan(self, k: int, t: float, X: np.ndarray, why: str) -> None:
        """Plan the route from the leader's position at step ``k`` (time ``t``)."""
        self.route = plan(self.scenario, t, X[0], k)
        self.events.append(route_event(t, why, self.route))

    def update(
        self, k: int, t: float, world: World, X: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The leader's target and the offsets at step ``k``, the obstacles as ``world``.

        A replan starts the step's guidance again from the top (the blocked test, then
        [`guide`][]), as the compiled engine does when it resumes after pausing for one."""
        if not self.planned:
            self.planned = True
            self.replan(k, t, X, "start")
        while self.route is not None:
            r = self.route
            if blocked_due(k, r.gp, r.gs):
                blocked_samples(r.P, r.S, r.gp, r.gs, self._samples)
                if (world.clearance(self._samples) < self.radius).any():
                    self.replan(k, t, X, "blocked")
                    if self.route is not None:
                        self.route.gs[LAST_BLOCKED] = k
                    continue
            if k % r.gp[HIDE_EVERY] == 0:
                slots = self.formation.targets(X)
                self.hidden[1:] = ~world.segments_clear(X[1:], slots[1:], self.radius)
            code = guide(k, X, self.formation.offsets, r.P, r.S, r.sections, self.ranks,
                         self.hidden, r.gp, r.gs, self.goal, self.offsets)  # fmt: skip
            if code == REPLAN:
                self.replan(k, t, X, "stalled")
                continue
            return self.goal, self.offsets
        return self.formation.goal, self.formation.offsets


def route_event(t: float, why: str, planned: Route | None) -> dict:
    """The event a (re)plan adds to the result: ``kind: route``, why, and the route's length
    and number of column sections (``null`` without a route)."""
    return {
        "kind": "route",
        "uav": 0,
        "t": t,
        "why": why,
        "length": None if planned is None else planned.length,
        "columns": None if planned is None else int(planned.sections.shape[0]),
    }
