"""The compiled engine: the loop of [`swarmfield.engine.loop`][], the fields of
[`swarmfield.method.fields`][] and the escape of [`swarmfield.method.escape`][] as one
numba-compiled whole run.

The numpy code is the specification; this engine computes the same steps in the same order
([`swarmfield.engine.compiled.shapes`][], the obstacles; [`swarmfield.engine.compiled.fields`][],
the fields, potentials and controllers; [`swarmfield.engine.compiled.escape`][], the annealing
escape with numpy's own random stream; this module, the loop with its vehicle limits, guard, exact
segment test and stopping rules), so a run gives the numpy trajectory to rounding (the tests hold
every shipped scenario it covers and seeded trap worlds to 1e-9). Compiled code pays no per-call
overhead, which is where a five-UAV step's time goes in numpy.

What it covers is [`unsupported`][]'s complement: every field planner (``apf``, ``aapf``,
``sa-apf``, ``dsa-aapf``, every escape option, UAV-UAV separation) among circles, spheres,
boxes and polygons, still or moving ([`swarmfield.engine.compiled.motion`][] moves them to each
step's start and end); ``sim.engine: auto`` picks this engine whenever it can. Compiled
functions are cached on disk (numba ``cache=True``), so only the first process after an
install pays the compilation (``benchmarks/scale.py`` measures both). The kernels called
every step allocate nothing and run without numba's reference counting
([`swarmfield.engine.compiled.shapes.lean`][]): `_run` makes their scratch once. From
`PARALLEL_FROM` UAVs on, the field of a step is computed on all threads;
[`simulate_batch`][] runs many scenarios side by side on the threads (the kernel releases
the GIL). See ``docs/engines.md``.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from swarmfield.engine.compiled import escape as esc
from swarmfield.engine.compiled import guidance as steer
from swarmfield.engine.compiled import safety as guard
from swarmfield.engine.compiled.fields import (
    ALPHA,
    CHUNKS,
    DT,
    LIMIT_A,
    LIMIT_V,
    MAX_STEP,
    MAX_STEPS,
    MIN_CLEAR,
    PARALLEL,
    PLANNER,
    RECORD_EVERY,
    SEP_GAIN,
    SEP_RADIUS,
    SEPARATION,
    STALL_FRACTION,
    STALL_SHARE,
    STALL_WINDOW,
    STOP_ON_HIT,
    TOL,
    control,
    field,
    field_scratch,
    fly,
    limit,
    near_pairs,
    separation,
    targets,
)
from swarmfield.engine.compiled.motion import TIMES, motion_arrays, place, step_times
from swarmfield.engine.compiled.shapes import clearance as point_clearance
from swarmfield.engine.compiled.shapes import crossed as segment_crossed
from swarmfield.engine.compiled.shapes import inline, jit, lean, n_obstacles, norm, obstacle_arrays
from swarmfield.engine.loop import (
    GUARD_ITERATIONS,
    GUARD_SLACK,
    PROGRESS_STEPS,
    describe_stop,
    final_slots,
    scene_box,
    stall_window,
    stalled_uavs,
)
from swarmfield.errors import ScenarioError, missing_extra
from swarmfield.method import guidance as guide_spec
from swarmfield.model.geometry import KIND_ORDER
from swarmfield.results.result import Result

if TYPE_CHECKING:
    from swarmfield.model.scenario import Scenario

try:
    import numba
except ImportError:  # pragma: no cover - exercised where the extra is absent
    numba = None

#: Planners the compiled engine steps, with their field's code in the kernel (the escape
#: planners add [`swarmfield.engine.compiled.escape`][]).
PLANNER_CODES = {"apf": 0, "aapf": 1, "sa-apf": 0, "dsa-aapf": 1}
DIRECTION_CODES = {"sign": 0, "sat": 1, "smooth": 2}
SHAPING_CODES = {"linear": 0, "finite-time": 1, "fixed-time": 2}
MODE_CODES = {"componentwise": 0, "direction": 1, "cruise": 2}
#: From this many UAVs on, a step's field is computed on all threads. Measured on 2 cores
#: (m = 100): threads against one 0.9-1.2x from 64 to 256 UAVs, 1.6x at 512, 2.0x at 1,000.
PARALLEL_FROM = 256
#: Chunks of UAVs per thread, so an uneven chunk does not hold the others up.
CHUNKS_PER_THREAD = 4
#: Stop codes of the kernel; 0 while running.
RUNNING, HIT_OBSTACLE, HIT_UAV, GOAL, TIMEOUT, BAD_VELOCITY, BLEW_UP, STALLED = range(8)
#: Escape events a run has room for at first (it pauses to make more when it needs them).
FIRST_EVENT_ROWS = 64


def unsupported(scenario: Scenario) -> str | None:
    """Why the compiled engine cannot run ``scenario``, or ``None`` when it can."""
    if numba is None:
        return "numba is not installed"
    other = {type(s).__name__ for s in scenario.world.shapes} - {k.__name__ for k in KIND_ORDER}
    if other:
        return f"obstacles of kind {', '.join(sorted(other))} are not compiled"
    name = scenario.planner.name
    if name not in PLANNER_CODES:
        return f"planner {name} is not compiled (only {', '.join(PLANNER_CODES)})"
    return None


def chosen(scenario: Scenario) -> bool:
    """Whether [`swarmfield.engine.simulate.simulate`][] runs ``scenario`` in this engine:
    ``sim.engine: compiled``, or ``auto`` where [`unsupported`][] finds nothing."""
    engine = scenario.sim.engine
    return engine == "compiled" or (engine == "auto" and unsupported(scenario) is None)


def cached() -> bool:
    """Whether the kernel is compiled in this process or its machine code is on disk, so a
    run starts at once (read from numba's cache index; ``True`` when that cannot be told)."""
    if numba is None or _run.signatures:
        return True
    try:
        return Path(_run._cache._cache_file._index_path).exists()
    except AttributeError:  # another numba's cache layout
        return True


def check(scenario: Scenario) -> None:
    """Refuse a scenario this engine cannot run:
    [`MissingExtraError`][swarmfield.errors.MissingExtraError] without numba, a [`ScenarioError`][]
    naming what [`unsupported`][] found."""
    if numba is None:
        raise missing_extra("the compiled engine needs the numba package", "fast")
    reason = unsupported(scenario)
    if reason is not None:
        raise ScenarioError(f"sim.engine: compiled cannot run this scenario: {reason}")


@inline
def _floor(clear, level):
    """The guard's floor for a UAV at clearance ``clear``
    ([`guard_steps`][swarmfield.engine.loop.guard_steps])."""
    return min(level, max(clear, 0.0)) - GUARD_SLACK


@lean
def _guard(x, dx, clear, level, obs, cell, buf, here):
    """One UAV's step shortened as [`swarmfield.engine.loop.guard_steps`][] does; ``here``
    is scratch for one point, shape ``(1, d)``."""
    length = norm(dx)
    floor = _floor(clear, level)
    if length <= clear - floor:
        return
    travelled = 0.0
    for _ in range(GUARD_ITERATIONS):
        for a in range(x.shape[0]):
            here[0, a] = x[a] + travelled * (dx[a] / length)
        room = point_clearance(here, 0, obs, cell, buf) - floor
        moving = room > 1e-12 * (1.0 + length)
        travelled = min(travelled + max(room, 0.0), length)
        if not (moving and travelled < length):
            break
    scale = travelled / length if length > 0 else 0.0
    for a in range(dx.shape[0]):
        dx[a] = dx[a] * scale


@lean
def _ahead(X, obs, mo, k, clearance, cell, buf):
    """Move the obstacles to step ``k``, where the step that ends there is checked (the
    guard and the exact segment test) and the next one starts, and the UAVs' clearances to
    them into ``clearance`` (the step's own are not read again). A run starts with them at
    ``t = 0`` ([`swarmfield.engine.compiled.shapes.obstacle_arrays`][])."""
    place(obs, mo, k)
    for i in range(X.shape[0]):
        clearance[i] = point_clearance(X, i, obs, cell, buf)


@jit
def _overlaps(X, radii, reach, before, X_before):
    """New body overlaps at ``X`` (pairs not overlapping at ``X_before``) and the first pair
    overlapping now, as in [`swarmfield.model.bodies.BodyContacts`][]."""
    new = 0
    first_i, first_j = -1, -1
    first, second = near_pairs(X, reach)
    for c in range(first.shape[0]):
        i, j = first[c], second[c]
        gap = norm(X[i] - X[j]) - radii[i] - radii[j]
        if gap < 0:
            if first_i < 0:  # the pairs come in lexicographic order
                first_i, first_j = i, j
            was = before and norm(X_before[i] - X_before[j]) - radii[i] - radii[j] < 0
            if not was:
                new += 1
    return new, first_i, first_j


@jit
def _run(X, goal, offsets, lap, obs, fp, ip, gamma, h, tau, radii, v_max, a_max, lo, hi, path,
         V, smoothed, inside_before, crossed, X_before, counters, reals, rec_k, rec_X, rec_u,
         rec_force, rec_goals, rec_zone, es, efp, eip, starts, mo, sf, st, gd, k_stop):  # fmt: skip
    """Steps from ``counters[0]`` until a stop or step ``k_stop``; state arrays change in
    place. ``counters``: step, frames kept, obstacle entries, body entries, stop code, two
    details, whether smoothing and bodies have a past, and why the run paused (1: for room
    for more events, 2: for a new route); ``reals``: smallest clearance, the deviation at the
    stop; ``mo``:
    the obstacles' motion ([`swarmfield.engine.compiled.motion.motion_arrays`][]); ``sf``:
    the safety filter's state ([`swarmfield.engine.compiled.safety.state`][]); ``st``: the
    stall test's marks, their steps and the distances at the start
    ([`swarmfield.engine.loop.Stall`][]); ``gd``: guidance's
    ([`swarmfield.engine.compiled.guidance.state`][]).

    Allocates the scratch of the steps once, then runs them in `_steps`, which
    allocates nothing and so runs without reference counting."""
    n, d = X.shape
    ws = (np.empty((n, d)), np.empty(n), np.empty(n, dtype=np.bool_), np.empty((n, d)),
          np.empty((n, d)), np.empty((n, d)), np.empty((n, d)), np.zeros((n, d)),
          np.empty((n, d)), np.empty((2, d)))  # fmt: skip
    scr = field_scratch(n, d, ip[CHUNKS], n_obstacles(obs))
    cell = np.zeros(3, dtype=np.int64)
    tmp = esc.probe(cell, scr[1][0], n, d)
    keep = np.ones(lap[1].shape[0], dtype=np.bool_)
    sscr = guard.scratch(n, d, max(sf[guard.INTS][guard.KEEP], 1), n_obstacles(obs),
                         ip[CHUNKS] if n >= ip[PARALLEL] else 1)  # fmt: skip
    _steps(X, goal, offsets, lap, obs, fp, ip, gamma, h, tau, radii, v_max, a_max, lo, hi, path,
           V, smoothed, inside_before, crossed, X_before, counters, reals, rec_k, rec_X, rec_u,
           rec_force, rec_goals, rec_zone, es, efp, eip, starts, mo, sf, st, gd, k_stop, ws, scr,
           tmp, keep, sscr)  # fmt: skip


@lean
def _steps(X, goal, offsets, lap, obs, fp, ip, gamma, h, tau, radii, v_max, a_max, lo, hi,
           path, V, smoothed, inside_before, crossed, X_before, counters, reals, rec_k, rec_X,
           rec_u, rec_force, rec_goals, rec_zone, es, efp, eip, starts, mo, sf, st, gd, k_stop,
           ws, scr, tmp, keep, sscr):  # fmt: skip
    """The steps of `_run` with its scratch: ``ws`` the per-UAV arrays of a step (and
    two spare vectors), ``scr`` the field's, ``tmp`` the escape's, ``keep`` the links',
    ``sscr`` the safety filter's."""
    n, d = X.shape
    goals, clearance, in_zone, att, rep, resultant, u, others, dX, spare = ws
    cell, buf = tmp[0], tmp[1]
    change, end = spare[0], spare[1:2]
    dt, tol, alpha, max_step, min_clear = fp[DT], fp[TOL], fp[ALPHA], fp[MAX_STEP], fp[MIN_CLEAR]
    max_steps, record_every, stop_on_hit = ip[MAX_STEPS], ip[RECORD_EVERY], ip[STOP_ON_HIT]
    limit_v, limit_a = ip[LIMIT_V], ip[LIMIT_A]
    window, fraction, share = ip[STALL_WINDOW], fp[STALL_FRACTION], fp[STALL_SHARE]
    mark, since, start = st
    reach = 0.0
    for i in range(n):
        reach = max(reach, 2.0 * radii[i])
    n_obst = n_obstacles(obs)
    escape = eip[esc.ON] == 1
    moving = mo[TIMES].shape[0] > 0
    field_args = (offsets, lap, obs, fp, ip, h, tau)
    restart = es[esc.FLAGS][:, esc.RESTART]
    safe = sf[guard.INTS][guard.ON] == 1
    guided = gd[steer.INTS][steer.ON] == 1
    r_max = 0.0
    for i in range(n):
        r_max = max(r_max, radii[i])
    while counters[0] < k_stop:
        k = counters[0]
        if (escape and es[esc.COUNTS][esc.N_EVENTS] + n > es[esc.EV_INT].shape[0]) or (
            safe and sf[guard.INTS][guard.N_EVENTS] + n > sf[guard.EVENTS].shape[0]
        ):
            counters[9] = 1
            return
        goal_k, offsets_k = goal, offsets
        if guided:
            if not steer.step(k, X, offsets, r_max, obs, cell, buf, gd):
                counters[9] = 2
                return
            goal_k, offsets_k = gd[steer.GOAL], gd[steer.OFFSETS]
        targets(X, goal_k, offsets_k, es[esc.FLAGS][:, esc.FOLLOWING],
                es[esc.VECTORS][esc.TRAIL_POINT], goals)  # fmt: skip
        cut = escape and esc.suspended(X, es, eip, lap, obs, keep, tmp)
        field(X, offsets_k, lap, keep, cut, obs, scr, fp, ip, h, tau, goals, clearance, in_zone,
              att, rep, resultant)  # fmt: skip
        if guided and safe and not moving:  # the filter, not the repulsion, keeps them clear
            for i in range(n):
                for a in range(d):
                    resultant[i, a] = att[i, a]
        if ip[SEPARATION]:
            separation(X, radii, fp[SEP_RADIUS], fp[SEP_GAIN], others)
            for i in range(n):
                for a in range(d):
                    resultant[i, a] += others[i, a]
        if ip[PLANNER] == 1 and counters[7] == 1:  # eq. 17, restarted after an escape
            for i in range(n):
                for a in range(d):
                    if restart[i]:
                        smoothed[i, a] = resultant[i, a]
                    else:
                        smoothed[i, a] = alpha * smoothed[i, a] + (1.0 - alpha) * resultant[i, a]
                restart[i] = 0
        else:
            for i in range(n):
                for a in range(d):
                    smoothed[i, a] = resultant[i, a]
            if ip[PLANNER] == 1:
                counters[7] = 1
        control(X, goals, smoothed, gamma, v_max, a_max, fp, ip, u, change, offsets_k, offsets)
        if escape and not guided:
            esc.update(k, X, goal, goals, in_zone, att, rep, others, u, es, efp, eip, starts,
                       field_args, gamma, v_max, a_max, tmp)  # fmt: skip
        if safe:
            guard.step(k, X, u, radii, v_max, a_max, limit_v, limit_a, dt, obs, mo, clearance, sf,
                       sscr, n >= ip[PARALLEL])  # fmt: skip
        for i in range(n):
            fly(u, V, i, v_max, a_max, dt, limit_v, limit_a, change)
            if limit_a:
                for a in range(d):
                    V[i, a] = u[i, a]
        new, pi, pj = 0, -1, -1
        if reach > 0:
            new, pi, pj = _overlaps(X, radii, reach, counters[8] == 1, X_before)
            for i in range(n):
                for a in range(d):
                    X_before[i, a] = X[i, a]
            counters[8] = 1
        counters[3] += new
        any_hit = False
        first_hit = -1
        deviation2 = 0.0
        finite = True
        away, stuck = False, True
        for i in range(n):
            inside = clearance[i] <= radii[i]
            if inside and not inside_before[i]:
                counters[2] += 1
            inside_before[i] = inside
            if (inside or crossed[i]) and first_hit < 0:
                first_hit = i
                any_hit = True
            reals[0] = min(reals[0], clearance[i])
            s = 0.0
            for a in range(d):
                s += (X[i, a] - goals[i, a]) ** 2
                finite = finite and np.isfinite(u[i, a])
            deviation2 = max(deviation2, s)
            if window >= 0:  # the stall test (Stall.stalled), to the final slot
                s = 0.0
                for a in range(d):
                    s += (X[i, a] - (goal[a] - offsets[i, a])) ** 2
                gap = np.sqrt(s) - tol
                if k == 0:
                    start[i] = max(gap, 0.0)
                if gap <= fraction * mark[i] or gap <= mark[i] - share * start[i]:
                    mark[i] = max(gap, 0.0)
                    since[i] = k
                if gap > 0:
                    away = True
                    stuck = stuck and k - since[i] >= window
        deviation = np.sqrt(deviation2)
        status = RUNNING
        if any_hit and stop_on_hit:
            status = HIT_OBSTACLE
            counters[5] = first_hit
            counters[6] = 0 if inside_before[first_hit] else 1
        elif pi >= 0 and stop_on_hit:
            status = HIT_UAV
            counters[5], counters[6] = pi, pj
        elif deviation < tol:
            status = GOAL
        elif away and stuck:
            status = STALLED
        elif k >= max_steps:
            status = TIMEOUT
        elif not finite:
            status = BAD_VELOCITY
        if status != RUNNING or k % record_every == 0:
            f = counters[1]
            rec_k[f] = k
            for i in range(n):
                rec_zone[f, i] = in_zone[i]
                for a in range(d):
                    rec_X[f, i, a] = X[i, a]
                    rec_u[f, i, a] = u[i, a]
                    rec_force[f, i, a] = smoothed[i, a]
                    rec_goals[f, i, a] = goals[i, a]
            counters[1] = f + 1
        if status != RUNNING:
            counters[4] = status
            reals[1] = deviation
            return
        if moving and n_obst > 0:
            _ahead(X, obs, mo, k + 1, clearance, cell, buf)
        big = 0.0
        for i in range(n):
            for a in range(d):
                dX[i, a] = dt * u[i, a]
            if max_step > 0:
                limit(dX[i], max_step)
            # Most steps are shorter than the room they have: tested here, the guard's call
            # (not inlined, so costly) is made only for the others.
            level = min_clear + radii[i]
            if min_clear >= 0 and norm(dX[i]) > clearance[i] - _floor(clearance[i], level):
                _guard(X[i], dX[i], clearance[i], level, obs, cell, buf, end)
            for a in range(d):
                big = max(big, abs(dX[i, a]))
        if k % record_every == 0:  # the frame keeps the velocity flown, not commanded
            f = counters[1] - 1
            for i in range(n):
                short = False
                for a in range(d):
                    short = short or dX[i, a] != dt * u[i, a]
                if short:
                    for a in range(d):
                        rec_u[f, i, a] = dX[i, a] / dt
        least = np.inf
        for i in range(n):
            crossed[i] = False
            least = min(least, clearance[i])
        if n_obst > 0 and not big * np.sqrt(d) < least:
            for i in range(n):
                step2 = 0.0
                for a in range(d):
                    step2 += dX[i, a] * dX[i, a]
                if step2 >= clearance[i] * clearance[i] and clearance[i] > 0:
                    for a in range(d):
                        end[0, a] = X[i, a] + dX[i, a]
                    if segment_crossed(X[i], end[0], obs) and (
                        point_clearance(end, 0, obs, cell, buf) > 0
                    ):
                        crossed[i] = True
                        counters[2] += 1
                        reals[0] = min(reals[0], 0.0)
        for i in range(n):
            for a in range(d):
                X[i, a] += dX[i, a]
        counters[0] = k + 1
        ok = True
        for i in range(n):
            for a in range(d):
                x = X[i, a]
                ok = ok and np.isfinite(x) and x >= lo[a] and x <= hi[a]
        if not ok:
            counters[4] = BLEW_UP
            return
        for i in range(n):
            path[i] += norm(dX[i])


@dataclass
class _Run:
    """One scenario's state in the kernel: its argument tuple (arrays changed in place) and
    what turns it into a [`Result`][]."""

    scenario: Scenario
    args: tuple
    rec: dict[str, np.ndarray]
    max_steps: int
    routes: list[dict]

    @property
    def counters(self) -> np.ndarray:
        return self.args[COUNTERS]

    @property
    def running(self) -> bool:
        return int(self.counters[4]) == RUNNING


#: Where the path lengths, the counters, the reals, the escape state, the safety filter's and
#: guidance's are in the kernel's argument tuple.
PATH, COUNTERS, REALS, ESCAPE, SAFETY, GUIDANCE = 15, 21, 22, 29, 34, 36


def _prepare(
    scenario: Scenario, threads: bool = True, spare: dict[str, np.ndarray] | None = None
) -> _Run:
    """The kernel's arguments for ``scenario``, recording arrays allocated at their final
    size (or ``spare``'s, a finished run's, when they have that size). ``threads=False``
    keeps each step's field on one thread (a batch runs its scenarios on the threads
    instead)."""
    check(scenario)
    sim, p = scenario.sim, scenario.planner
    X = scenario.start.copy()
    n, d = X.shape
    f = scenario.formation_model
    lap = f.laplacian
    obs = obstacle_arrays(scenario)
    c = scenario.planner.controller
    aapf = PLANNER_CODES[p.name] == 1
    fp = np.array(
        [
            p.k_att0,
            p.k_rep,
            p.rho0,
            p.b if aapf else 0.0,
            p.rho_g if aapf else 0.0,
            sim.dt,
            sim.tol,
            p.alpha if aapf else 0.0,
            -1.0 if sim.max_step is None else sim.max_step,
            -1.0 if sim.min_clearance is None else sim.min_clearance,
            0.0 if p.separation is None else p.separation.radius,
            0.0 if p.separation is None else p.separation.gain,
            0.0 if sim.stall is None else sim.stall.fraction,
            0.0 if sim.stall is None else sim.stall.share,
            c.approach,
            c.brake,
        ]
    )
    max_steps = round(sim.t_max / sim.dt)
    v_max, a_max = scenario.limit("v_max"), scenario.limit("a_max")
    ip = np.array(
        [
            PLANNER_CODES[p.name],
            int(p.adaptive_gain == "goal"),
            DIRECTION_CODES[c.s],
            SHAPING_CODES[c.phi],
            MODE_CODES[c.mode],
            max_steps,
            sim.record_every,
            int(sim.collision == "stop"),
            int(v_max is not None),
            int(a_max is not None),
            PARALLEL_FROM if threads else np.iinfo(np.int64).max,
            CHUNKS_PER_THREAD * numba.get_num_threads() if threads else 1,
            int(p.separation is not None),
            stall_window(scenario),
        ],
        dtype=np.int64,
    )
    frames = max_steps // sim.record_every + 2
    rec = (
        spare
        if spare is not None and spare["X"].shape == (frames, n, d)
        else _recording(frames, n, d)
    )
    lo, hi = scene_box(scenario)
    path = np.zeros(n)
    V, smoothed, X_before = np.zeros((n, d)), np.zeros((n, d)), np.zeros((n, d))
    inside_before = np.zeros(n, dtype=bool)
    crossed = np.zeros(n, dtype=bool)
    counters = np.zeros(10, dtype=np.int64)
    reals = np.array([np.inf, np.nan])
    efp, eip, starts = esc.settings(scenario)
    es = esc.state(scenario, np.random.default_rng(scenario.seed), bool(eip[esc.ON]),
                   FIRST_EVENT_ROWS)  # fmt: skip
    sf = guard.state(scenario, FIRST_EVENT_ROWS)
    laplacian = (lap.indptr.astype(np.int64), lap.indices.astype(np.int64), lap.data.astype(float))
    routes: list[dict] = []
    route = None
    if p.guidance is not None:
        route = guide_spec.plan(scenario, 0.0, X[0], 0)
        routes.append(guide_spec.route_event(0.0, "start", route))
    args = (
        X, np.ascontiguousarray(f.goal), np.ascontiguousarray(f.offsets), laplacian, obs, fp, ip,
        scenario.gamma,
        scenario.per_uav("h") if aapf else np.zeros(n),
        scenario.per_uav("tau") if aapf else np.zeros(n), scenario.radius,
        np.zeros(n) if v_max is None else v_max, np.zeros(n) if a_max is None else a_max,
        lo, hi, path, V, smoothed, inside_before, crossed, X_before, counters, reals,
        rec["k"], rec["X"], rec["u"], rec["force"], rec["goals"], rec["in_zone"], es, efp, eip,
        starts, motion_arrays(scenario, obs, max_steps), sf,
        (np.full(n, np.inf), np.zeros(n, dtype=np.int64), np.zeros(n)),
        steer.state(scenario, route),
    )  # fmt: skip
    assert args[PATH] is path and args[COUNTERS] is counters and args[REALS] is reals
    assert args[ESCAPE] is es and args[SAFETY] is sf
    return _Run(scenario, args, rec, max_steps, routes)


def _recording(frames: int, n: int, d: int) -> dict[str, np.ndarray]:
    """Recording arrays for ``frames`` frames of ``n`` UAVs in ``d`` dimensions."""
    return {
        "k": np.empty(frames, dtype=np.int64),
        "X": np.empty((frames, n, d)),
        "u": np.empty((frames, n, d)),
        "force": np.empty((frames, n, d)),
        "goals": np.empty((frames, n, d)),
        "in_zone": np.empty((frames, n), dtype=bool),
    }


def _result(run: _Run, wall: float) -> Result:
    """The [`Result`][] of a run the kernel has stopped."""
    scenario, sim, rec = run.scenario, run.scenario.sim, run.rec
    counters, reals = run.args[COUNTERS], run.args[REALS]
    k, kept, code = int(counters[0]), int(counters[1]), int(counters[4])
    t = round(k * sim.dt, 12)
    if code == HIT_OBSTACLE:
        how = "entered" if counters[6] == 0 else "passed through"
        status, message = describe_stop("obstacle", t, k, uav=int(counters[5]), how=how)
    elif code == HIT_UAV:
        status, message = describe_stop("bodies", t, k, pair=(int(counters[5]), int(counters[6])))
    elif code == GOAL:
        status, message = describe_stop("goal", t, k)
    elif code == STALLED:
        uavs = stalled_uavs(rec["X"][kept - 1], final_slots(scenario), sim.tol)
        window = stall_window(scenario) * sim.dt
        status, message = describe_stop("stalled", t, k, uavs=uavs, window=window)
    elif code == TIMEOUT:
        status, message = describe_stop("timeout", t, k, t_max=sim.t_max, deviation=float(reals[1]))
    else:
        status, message = describe_stop("velocity" if code == BAD_VELOCITY else "blew_up", t, k)
    # Frames are the steps 0, every, 2 every, ... and last the stop's, which may fall between.
    times = np.empty(kept)
    times[:-1] = step_times(sim.dt, sim.record_every, run.max_steps)[: kept - 1]
    times[-1] = round(int(rec["k"][kept - 1]) * sim.dt, 12)
    return Result(
        scenario=scenario,
        t=times,
        **{key: rec[key][:kept].copy() for key in ("X", "u", "force", "goals", "in_zone")},
        status=status,
        message=message,
        t_end=t,
        steps=k,
        path_length=run.args[PATH],
        min_obstacle_clearance=float(reals[0]),
        collisions=int(counters[2]),
        uav_collisions=int(counters[3]),
        diverged_step=k if code in (BAD_VELOCITY, BLEW_UP) else None,
        events=esc.events(run.args[ESCAPE], scenario)
        + run.routes
        + guard.events(run.args[SAFETY], sim.dt),
        wall_time_s=wall,
        engine="compiled",
    )


def _advance(run: _Run, stop: int) -> None:
    """Step ``run`` in the kernel to its stop or to step ``stop``, giving it more room for
    escape or safety events whenever it pauses for it (twice the rows each time), and a new
    route whenever it pauses for one."""
    n = run.scenario.n
    while True:
        _run(*run.args, stop)
        why = run.counters[9]
        if not why:
            return
        run.counters[9] = 0
        if why == 2:
            k = int(run.counters[0])
            gd = steer.replanned(run.scenario, run.args[GUIDANCE], run.args[0], k, run.routes)
            run.args = (*run.args[:GUIDANCE], gd, *run.args[GUIDANCE + 1 :])
            continue
        es = list(run.args[ESCAPE])
        if es[esc.COUNTS][esc.N_EVENTS] + n > es[esc.EV_INT].shape[0]:
            for key in (esc.EV_INT, esc.EV_REAL):
                es[key] = np.concatenate([es[key], np.zeros_like(es[key])])
        sf = run.args[SAFETY]
        if guard.full(sf, n):
            sf = guard.grown(sf)
        run.args = (*run.args[:ESCAPE], tuple(es), *run.args[ESCAPE + 1 : SAFETY], sf,
                    *run.args[SAFETY + 1 :])  # fmt: skip


def _pauses(max_steps: int, progress: bool) -> list[int]:
    """The steps to pause at: where the numpy loop reports progress, then the last step."""
    if not progress or max_steps <= 0:
        return [max_steps + 1]
    j = np.arange(1, PROGRESS_STEPS + 1)
    return [*np.unique(-(-j * max_steps // PROGRESS_STEPS)).tolist(), max_steps + 1]


def simulate_compiled(
    scenario: Scenario, progress: Callable[[float], None] | None = None
) -> Result:
    """Run ``scenario`` in the compiled engine; the same [`Result`][] as
    [`swarmfield.engine.simulate.simulate`][] gives (see the module docstring for what it covers).

    Raises
    ------
    MissingExtraError
        numba is not installed.
    ScenarioError
        The scenario needs something the engine does not compile ([`unsupported`][]).
    """
    wall0 = time.perf_counter()
    run = _prepare(scenario)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore", under="ignore"):
        for stop in _pauses(run.max_steps, progress is not None):
            _advance(run, stop)
            if not run.running:
                break
            if progress is not None:
                progress(stop * scenario.sim.dt)
    return _result(run, time.perf_counter() - wall0)


@contextlib.contextmanager
def one_thread() -> Iterator[None]:
    """Compiled code on one thread inside the block, a batch included (for worker processes
    that are the parallelism themselves); nothing without numba."""
    if numba is None:
        yield
        return
    before = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        yield
    finally:
        numba.set_num_threads(before)


#: UAV-steps a run of a batch makes between two returns to Python, where Ctrl-C is seen
#: (20,000 steps of five UAVs, 100 of a thousand: well under a second either way).
BATCH_PAUSE_UAV_STEPS = 100_000


#: Each batch thread's last recording arrays, which its next run of the same size writes into
#: (a result holds copies): new ones cost a run the memory mapping and page faults of fresh
#: memory, and their release a second mapping call that interrupts the other threads.
_spare = threading.local()


def _alone(scenario: Scenario, stop_flag: threading.Event) -> Result | None:
    """One run of a batch, on the calling thread: prepared, stepped to its stop
    `BATCH_PAUSE_UAV_STEPS` UAV-steps at a time (the kernel releases the GIL, so runs
    on other threads step meanwhile) and trimmed to its recorded frames. Gives up between two
    pauses once ``stop_flag`` is set (``None`` if it was set before the run began)."""
    if stop_flag.is_set():
        return None
    wall0 = time.perf_counter()
    run = _prepare(scenario, threads=False, spare=getattr(_spare, "rec", None))
    pause = max(1, BATCH_PAUSE_UAV_STEPS // max(scenario.n, 1))
    stop = 0
    with np.errstate(over="ignore", invalid="ignore", divide="ignore", under="ignore"):
        while run.running and stop <= run.max_steps and not stop_flag.is_set():
            stop = min(stop + pause, run.max_steps + 1)
            _advance(run, stop)
    result = _result(run, time.perf_counter() - wall0)
    _spare.rec = run.rec
    return result


def simulate_batch(
    scenarios: Sequence[Scenario], progress: Callable[[int], None] | None = None
) -> list[Result]:
    """Run many scenarios the compiled engine covers side by side on the threads of one
    process; each result equals [`simulate_compiled`][]'s for the same scenario.

    Every scenario is checked first; then ``numba.get_num_threads()`` threads each take the
    next scenario, prepare its state, step it to its stop in the compiled kernel (which
    releases the GIL) and trim its recording, so only as many full-size recordings exist at
    once as there are threads. A run's field stays on its thread. The kernel returns to
    Python every `BATCH_PAUSE_UAV_STEPS` UAV-steps, where Ctrl-C stops the batch.
    ``progress`` is told how many runs have finished, as each does; a result's
    ``wall_time_s`` is the time its own preparation and steps took.

    Raises
    ------
    MissingExtraError
        numba is not installed.
    ScenarioError
        A scenario needs something the engine does not compile ([`unsupported`][]).
    """
    if not scenarios:
        return []
    for sc in scenarios:
        check(sc)
    results: list[Result | None] = [None] * len(scenarios)
    stop_flag = threading.Event()
    workers = max(1, min(numba.get_num_threads(), len(scenarios)))
    with concurrent.futures.ThreadPoolExecutor(workers) as pool:
        futures = {pool.submit(_alone, sc, stop_flag): k for k, sc in enumerate(scenarios)}
        try:
            for done, future in enumerate(concurrent.futures.as_completed(futures), start=1):
                results[futures[future]] = future.result()
                if progress is not None:
                    progress(done)
        except BaseException:  # Ctrl-C: the threads stop at their next pause
            stop_flag.set()
            raise
    return results  # type: ignore[return-value]
