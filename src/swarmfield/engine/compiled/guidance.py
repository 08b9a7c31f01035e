"""Guidance ([`swarmfield.method.guidance`][], ``planner.guidance``) for the compiled engine.

The step functions are numpy's own ([`swarmfield.method.guidance.GUIDE`][]), compiled as they
are (numba's ``register_jitable``); the blocked and hidden-slot tests measure the obstacles
with the engine's clearance and sphere tracing, as
[`Guide.update`][swarmfield.method.guidance.Guide.update] does with the world's. The routes are
planned in Python: [`step`][] asks for one by returning ``False`` with the reason in the
integers, the kernel pauses before the step, [`replanned`][] makes the new state and the
kernel takes the step again from its start, as the numpy guide starts its step again after a
replan.

State travels as one tuple ([`state`][]): the route, its arc lengths, its column sections,
the column ranks, the hidden-slot flags, the settings and state of
[`guide`][swarmfield.method.guidance.guide], the step's leader target and offsets, the
integers (on, the request) and scratch for the tests.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from swarmfield.engine.compiled.shapes import clearance as point_clearance
from swarmfield.engine.compiled.shapes import lean, segment_clear
from swarmfield.method import guidance as spec

try:
    from numba.extending import register_jitable
except ImportError:  # pragma: no cover - exercised where the extra is absent
    register_jitable = None

if TYPE_CHECKING:
    from swarmfield.model.scenario import Scenario

#: Positions in the state tuple.
(ROUTE, ARC, SECTIONS, RANKS, HIDDEN, GP, GS, GOAL, OFFSETS, INTS, SAMPLES,
 SLOT) = range(12)  # fmt: skip
#: Positions in the integers: whether a route is flown, and the request to Python.
ON, REQUEST = range(2)
#: Requests: none, a replan because the route is blocked, or because the leader stalled.
NONE, BLOCKED, STALLED = range(3)
#: Why a replan was asked for, as the numpy guide names it.
WHY = {BLOCKED: "blocked", STALLED: "stalled"}

if register_jitable is not None:
    for _fn in spec.GUIDE:
        register_jitable(_fn)


def state(scenario: Scenario, route: spec.Route | None) -> tuple[np.ndarray, ...]:
    """The kernel's guidance state for ``route`` (``None``: guidance off or no route; arrays
    of the right kinds, unread)."""
    n, d = scenario.n, scenario.dim
    f = scenario.formation_model
    ints = np.zeros(2, dtype=np.int64)
    if route is None:
        P, S, sections = np.zeros((1, d)), np.zeros(1), np.zeros((0, 2))
        gp, gs = np.zeros(spec.HIDE_EVERY + 1), np.zeros(spec.COLUMN + 1)
    else:
        P, S, sections, gp, gs = route.P, route.S, route.sections, route.gp, route.gs
        ints[ON] = 1
    return (
        np.ascontiguousarray(P, dtype=float), np.ascontiguousarray(S, dtype=float),
        np.ascontiguousarray(sections, dtype=float), spec.ranks(f.offsets),
        np.zeros(n, dtype=np.bool_), gp, gs, f.goal.copy(), f.offsets.copy(), ints,
        np.zeros((spec.BLOCKED_SAMPLES, d)), np.zeros((2, d)),
    )  # fmt: skip


def replanned(
    scenario: Scenario, gd: tuple[np.ndarray, ...], X: np.ndarray, k: int, events: list[dict]
) -> tuple[np.ndarray, ...]:
    """The state after the replan the kernel asked for at step ``k`` (the hidden flags
    carried over), with its event added to ``events``."""
    why = WHY[int(gd[INTS][REQUEST])]
    t = round(k * scenario.sim.dt, 12)
    route = spec.plan(scenario, t, X[0], k)
    events.append(spec.route_event(t, why, route))
    if route is not None and why == "blocked":
        route.gs[spec.LAST_BLOCKED] = k
    new = state(scenario, route)
    new[HIDDEN][:] = gd[HIDDEN]
    return new


@lean
def step(k, X, offsets, radius, obs, cell, buf, gd):
    """Guidance at step ``k`` into the state's target and offsets; ``False`` (with
    the request set) where a replan must come first."""
    P, S, sections, ranks, hidden, gp, gs = gd[0], gd[1], gd[2], gd[3], gd[4], gd[5], gd[6]
    goal, offs, ints, samples, slot = gd[7], gd[8], gd[9], gd[10], gd[11]
    n, d = X.shape
    if spec.blocked_due(k, gp, gs):
        spec.blocked_samples(P, S, gp, gs, samples)
        for q in range(samples.shape[0]):
            if point_clearance(samples, q, obs, cell, buf) < radius:
                ints[REQUEST] = BLOCKED
                return False
    if k % gp[spec.HIDE_EVERY] == 0:
        for i in range(1, n):
            for a in range(d):
                slot[0, a] = X[0, a] - offsets[i, a]
            hidden[i] = not segment_clear(X[i], slot[0], radius, obs, cell, buf, slot[1:2])
    code = spec.guide(k, X, offsets, P, S, sections, ranks, hidden, gp, gs, goal, offs)
    if code == spec.REPLAN:
        ints[REQUEST] = STALLED
        return False
    return True
