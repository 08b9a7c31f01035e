"""The compiled engine: the loop of :mod:`swarmfield.simulate` and the fields of
:mod:`swarmfield.fields` as one numba-compiled whole run.

The numpy code is the specification; this module computes the same steps in the same order
(goal and consensus attraction, eq. 13; goal-scaled repulsion, eqs. 14-16, or the classical
one, eq. 9; adaptive gain, eq. 18; smoothing, eq. 17; the Table 1 controllers, eq. 19; vehicle
limits; the clearance guard, the exact segment test and the stopping rules), so a run gives
the numpy trajectory to rounding (the tests hold every supported shipped scenario to 1e-9).
Compiled code pays no per-call overhead, which is where a five-UAV step's time goes in numpy.

What it covers is :func:`unsupported`'s complement: the planners ``apf`` and ``aapf`` among
still circles, spheres and boxes. Escapes (``sa-apf``, ``dsa-aapf``), UAV-UAV separation,
polygons and moving obstacles run in numpy; ``sim.engine: auto`` picks this engine whenever it
can. Compiled functions are cached on disk (numba ``cache=True``), so only the first process
after an install pays the compilation (``benchmarks/scale.py`` measures both). From
:data:`PARALLEL_FROM` UAVs on, the field of a step is computed on all threads;
:func:`simulate_batch` runs many scenarios side by side on the threads (the kernel releases the
GIL). See ``docs/engines.md``.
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

from swarmfield.errors import ScenarioError, missing_extra
from swarmfield.fields._pairs import RHO_FLOOR
from swarmfield.fields.aapf import GAIN_DELTA, RHO_G_FLOOR
from swarmfield.result import Result
from swarmfield.simulate import (
    GUARD_ITERATIONS,
    GUARD_SLACK,
    PROGRESS_STEPS,
    describe_stop,
    scene_box,
)

if TYPE_CHECKING:
    from swarmfield.scenario import Scenario

try:
    import numba
except ImportError:  # pragma: no cover - exercised where the extra is absent
    numba = None

#: Planners the compiled engine steps, with their code in the kernel.
PLANNER_CODES = {"apf": 0, "aapf": 1}
DIRECTION_CODES = {"sign": 0, "sat": 1, "smooth": 2}
SHAPING_CODES = {"linear": 0, "finite-time": 1, "fixed-time": 2}
#: From this many UAVs on, a step's field is computed on all threads. Measured on 2 cores
#: (m = 100): threads against one 0.9-1.2x from 64 to 256 UAVs, 1.6x at 512, 2.0x at 1,000.
PARALLEL_FROM = 256
#: Chunks of UAVs per thread, so an uneven chunk does not hold the others up.
CHUNKS_PER_THREAD = 4
#: Stop codes of the kernel; 0 while running.
RUNNING, HIT_OBSTACLE, HIT_UAV, GOAL, TIMEOUT, BAD_VELOCITY, BLEW_UP = range(7)


def unsupported(scenario: Scenario) -> str | None:
    """Why the compiled engine cannot run ``scenario``, or ``None`` when it can."""
    if numba is None:
        return "numba is not installed"
    name = scenario.planner.name
    if name not in PLANNER_CODES:
        return f"planner {name} is not compiled (only {', '.join(PLANNER_CODES)})"
    if scenario.planner.separation is not None:
        return "planner.separation is not compiled"
    for k, o in enumerate(scenario.obstacles):
        if o.polygon is not None:
            return f"obstacles[{k}] is a polygon (not compiled)"
        if o.motion is not None:
            return f"obstacles[{k}] moves (not compiled)"
    return None


def chosen(scenario: Scenario) -> bool:
    """Whether :func:`swarmfield.simulate.simulate` runs ``scenario`` in this engine:
    ``sim.engine: compiled``, or ``auto`` where :func:`unsupported` finds nothing."""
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
    """Refuse a scenario this engine cannot run: :class:`MissingExtraError` without numba, a
    :class:`ScenarioError` naming what :func:`unsupported` found."""
    if numba is None:
        raise missing_extra("the compiled engine needs the numba package", "fast")
    reason = unsupported(scenario)
    if reason is not None:
        raise ScenarioError(f"sim.engine: compiled cannot run this scenario: {reason}")


def _jit(fn: Callable) -> Callable:
    return fn if numba is None else numba.njit(cache=True, fastmath=False, nogil=True)(fn)


@_jit
def _norm(v):
    s = 0.0
    for a in range(v.shape[0]):
        s += v[a] * v[a]
    return np.sqrt(s)


# The helpers below are kept small, so the compiler inlines them: a call it does not inline
# costs about 100 ns here with array arguments, twenty times the distance it computes.


@_jit
def _centre_gap(P, i, cc, j):
    """Distance from ``P[i]`` to the centre of circle ``j``."""
    s = 0.0
    for a in range(P.shape[1]):
        g = P[i, a] - cc[j, a]
        s += g * g
    return np.sqrt(s)


@_jit
def _circle_rho(P, i, cc, cr, j):
    """Signed distance of point ``P[i]`` to circle ``j`` (as :meth:`Circles.signed_distance`)."""
    return _centre_gap(P, i, cc, j) - cr[j]


@_jit
def _box_rho(P, i, bc, bh, j):
    """Signed distance of ``P[i]`` to box ``j`` (as :meth:`Boxes.signed_distance`)."""
    out = 0.0
    most = -np.inf
    for a in range(P.shape[1]):
        q = abs(P[i, a] - bc[j, a]) - bh[j, a]
        if q > 0.0:
            out += q * q
        most = max(most, q)
    return np.sqrt(out) + min(most, 0.0)


@_jit
def _circle_normal(P, i, cc, j, normal):
    """``grad rho`` of circle ``j`` at ``P[i]`` into ``normal`` (as :meth:`Circles.normal`)."""
    gap = _centre_gap(P, i, cc, j)
    for a in range(P.shape[1]):
        normal[a] = (P[i, a] - cc[j, a]) / gap if gap > 0 else 0.0


@_jit
def _box_normal(P, i, bc, bh, j, normal):
    """``grad rho`` of box ``j`` at ``P[i]`` into ``normal`` (as :meth:`Boxes.normal`)."""
    d = P.shape[1]
    s = 0.0
    axis, most = 0, -np.inf
    for a in range(d):
        q = abs(P[i, a] - bc[j, a]) - bh[j, a]
        if q > most:
            axis, most = a, q
        if q > 0.0:
            s += q * q
    out_norm = np.sqrt(s)
    for a in range(d):
        q = abs(P[i, a] - bc[j, a]) - bh[j, a]
        side = np.sign(P[i, a] - bc[j, a])
        if out_norm > 0:
            normal[a] = side * (max(q, 0.0) / out_norm)
        else:
            normal[a] = side if a == axis else 0.0


@_jit
def _cell(P, i, origin, h, c):
    """The grid cell of ``P[i]`` into ``c`` (three coordinates, unclamped; the third stays 0
    in 2D)."""
    for a in range(P.shape[1]):
        c[a] = np.int64(np.floor((P[i, a] - origin[a]) / h))


@_jit
def _gather(dims, start, items, c, ring, buf):
    """Obstacles of the grid cells at Chebyshev distance ``ring`` from cell ``c`` (``ring``
    0: the cell itself; -1: the 3^d cells around it), into ``buf``; how many."""
    reach = 1 if ring < 0 else ring
    count = 0
    for x in range(max(c[0] - reach, 0), min(c[0] + reach, dims[0] - 1) + 1):
        for y in range(max(c[1] - reach, 0), min(c[1] + reach, dims[1] - 1) + 1):
            for z in range(max(c[2] - reach, 0), min(c[2] + reach, dims[2] - 1) + 1):
                if ring >= 0 and max(abs(x - c[0]), abs(y - c[1]), abs(z - c[2])) != ring:
                    continue
                cell = (x * dims[1] + y) * dims[2] + z
                for e in range(start[cell], start[cell + 1]):
                    buf[count] = items[e]
                    count += 1
    return count


@_jit
def _sort_small(buf, count):
    """Insertion sort of ``buf[:count]`` in place (a few candidates; no allocation)."""
    for e in range(1, count):
        v = buf[e]
        f = e - 1
        while f >= 0 and buf[f] > v:
            buf[f + 1] = buf[f]
            f -= 1
        buf[f + 1] = v


@_jit
def _clearance(P, i, obs, c, buf):
    """Smallest signed distance of point ``P[i]`` to any obstacle: every obstacle without the
    grid (or from outside it); else ring by ring of cells around it until no farther ring can
    hold a nearer one (cells of ring ``r + 1`` and beyond are ``r`` cell widths away)."""
    cc, cr, bc, bh = obs[0], obs[1], obs[2], obs[3]
    origin, dims, start, items, grid_on = obs[6], obs[7], obs[8], obs[9], obs[10]
    h, r_max, on = grid_on[0], grid_on[1], grid_on[2]
    mc = cc.shape[0]
    best = np.inf
    c[:] = 0
    _cell(P, i, origin, h, c)
    outside = False
    for a in range(3):
        outside = outside or c[a] < 0 or c[a] >= dims[a]
    if on == 0.0 or outside:
        for j in range(mc):
            best = min(best, _circle_rho(P, i, cc, cr, j))
        for j in range(bc.shape[0]):
            best = min(best, _box_rho(P, i, bc, bh, j))
        return best
    ring = 0
    while True:
        for e in range(_gather(dims, start, items, c, ring, buf)):
            j = buf[e]
            rho = _circle_rho(P, i, cc, cr, j) if j < mc else _box_rho(P, i, bc, bh, j - mc)
            best = min(best, rho)
        covered = True
        for a in range(3):
            covered = covered and c[a] - ring <= 0 and c[a] + ring >= dims[a] - 1
        if ring * h - r_max >= best or covered:
            return best
        ring += 1


@_jit
def _crossed(p, q, obs):
    """Whether segment ``p -> q`` meets a circle or a box (closed sets), exactly."""
    cc, cr, lows, highs = obs[0], obs[1], obs[4], obs[5]
    d = p.shape[0]
    v = q - p
    vv = 0.0
    for a in range(d):
        vv += v[a] * v[a]
    for j in range(cc.shape[0]):
        wv = 0.0
        for a in range(d):
            wv += (cc[j, a] - p[a]) * v[a]
        along = wv / vv if vv > 0 else 0.0
        along = min(max(along, 0.0), 1.0)
        g = 0.0
        for a in range(d):
            e = cc[j, a] - p[a] - along * v[a]
            g += e * e
        if g <= cr[j] ** 2:
            return True
    for j in range(lows.shape[0]):
        enter, leave = -np.inf, np.inf
        for a in range(d):
            lo = lows[j, a] - p[a]
            hi = highs[j, a] - p[a]
            if v[a] == 0.0:
                if lo <= 0 and hi >= 0:
                    t_in, t_out = -np.inf, np.inf
                else:
                    t_in, t_out = np.inf, -np.inf
            else:
                t1, t2 = lo / v[a], hi / v[a]
                t_in, t_out = min(t1, t2), max(t1, t2)
            enter = max(enter, t_in)
            leave = min(leave, t_out)
        if enter <= leave and leave >= 0.0 and enter <= 1.0:
            return True
    return False


@_jit
def _shape_s(z, code):
    if code == 0:
        return np.sign(z)
    if code == 1:
        return min(max(10.0 * z, -1.0), 1.0)
    return z / (abs(z) + 0.1)


@_jit
def _shape_phi(a, code):
    if code == 0:
        return a
    if code == 1:
        return 2.0 * np.sqrt(a)
    r = np.sqrt(a)
    return 2.0 * r + 2.0 * a * r


@_jit
def _limit(v, cap):
    """Shorten ``v`` in place to at most ``cap`` in norm (as :func:`vehicle.limit_norm`)."""
    norm = _norm(v)
    if norm > cap:
        scale = min(1.0, cap / norm)
        for a in range(v.shape[0]):
            v[a] = v[a] * scale


@_jit
def _field_rows(lo, hi, X, Y, goals, lap_ptr, lap_idx, lap_val, obs, buf, fp, ip, h, tau,
                clearance, in_zone, force):  # fmt: skip
    """:func:`_field` for the UAVs ``lo..hi-1``, with scratch arrays of their own."""
    d = X.shape[1]
    planner, gain_goal_only = ip[0], ip[1]
    k0, k_rep, rho0, b, rho_g_thr = fp[0], fp[1], fp[2], fp[3], fp[4]
    normal = np.zeros(d)
    rep = np.zeros(d)
    rel = np.zeros(d)
    cell = np.zeros(3, dtype=np.int64)
    cc, cr, bc, bh = obs[0], obs[1], obs[2], obs[3]
    origin, dims, start, items = obs[6], obs[7], obs[8], obs[9]
    h_cell, on = obs[10][0], obs[10][2]
    mc = cc.shape[0]
    m = mc + bc.shape[0]
    for i in range(lo, hi):
        for a in range(d):
            rel[a] = X[i, a] - goals[i, a]
        rho_g = _norm(rel)
        safe = max(rho_g, RHO_G_FLOOR)
        for a in range(d):
            rep[a] = 0.0
        best = np.inf
        if on == 0.0:
            count = m
            for j in range(m):
                buf[j] = j
        else:
            cell[:] = 0
            _cell(X, i, origin, h_cell, cell)
            count = _gather(dims, start, items, cell, -1, buf)
            _sort_small(buf, count)  # the order of the numpy sums
        for e in range(count):
            j = buf[e]
            rho = _circle_rho(X, i, cc, cr, j) if j < mc else _box_rho(X, i, bc, bh, j - mc)
            best = min(best, rho)
            if rho < rho0:
                if j < mc:
                    _circle_normal(X, i, cc, j, normal)
                else:
                    _box_normal(X, i, bc, bh, j - mc, normal)
                r = max(rho, RHO_FLOOR)
                gap = 1.0 / r - 1.0 / rho0
                if planner == 0:
                    for a in range(d):
                        rep[a] += (k_rep * gap / r**2) * normal[a]
                else:
                    away = k_rep * gap / r**2 * safe**b
                    toward = -0.5 * b * k_rep * gap**2 * safe ** (b - 1.0)
                    for a in range(d):
                        rep[a] += away * normal[a] + toward * (rel[a] / safe)
        if best >= rho0:  # no obstacle within rho0: the nearest is farther
            best = _clearance(X, i, obs, cell, buf)
        clearance[i] = best
        in_zone[i] = best < rho0
        if planner == 0:
            k = k0
            c = k0
        else:
            if in_zone[i]:
                k = k0
            elif rho_g < rho_g_thr:
                k = h[i] * k0
            else:
                k = tau[i] * k0 / (rho_g + GAIN_DELTA)
            c = k0 if gain_goal_only else k
        for a in range(d):
            consensus = 0.0
            if planner == 1:
                for e in range(lap_ptr[i], lap_ptr[i + 1]):
                    consensus += lap_val[e] * Y[lap_idx[e], a]
            force[i, a] = (-k * rel[a] - c * consensus) + rep[a]


@_jit
def _field(X, goal, offsets, lap_ptr, lap_idx, lap_val, obs, bufs, fp, ip, h, tau,
           goals, clearance, in_zone, force):  # fmt: skip
    """The resultant (eq. 10) at ``X`` into ``force``, with targets, clearances and zones;
    from ``ip[10]`` UAVs on, in ``bufs.shape[0]`` chunks of UAVs over the threads (each UAV's
    row is computed alone, so the threads change nothing in the result)."""
    n, d = X.shape
    for i in range(n):
        for a in range(d):
            goals[i, a] = X[0, a] - offsets[i, a] if i > 0 else goal[a]
    Y = X + offsets
    if n >= ip[10]:
        _field_chunks(X, Y, goals, lap_ptr, lap_idx, lap_val, obs, bufs, fp, ip, h, tau,
                      clearance, in_zone, force)  # fmt: skip
    else:
        _field_rows(0, n, X, Y, goals, lap_ptr, lap_idx, lap_val, obs, bufs[0], fp, ip, h, tau,
                    clearance, in_zone, force)  # fmt: skip


def _parallel(fn: Callable) -> Callable:
    return fn if numba is None else numba.njit(cache=True, parallel=True)(fn)


_prange = range if numba is None else numba.prange


@_parallel
def _field_chunks(X, Y, goals, lap_ptr, lap_idx, lap_val, obs, bufs, fp, ip, h, tau,
                  clearance, in_zone, force):  # fmt: skip
    """:func:`_field_rows` over ``bufs.shape[0]`` chunks of UAVs, in parallel."""
    n = X.shape[0]
    chunks = bufs.shape[0]
    for ch in _prange(chunks):
        _field_rows(ch * n // chunks, (ch + 1) * n // chunks, X, Y, goals, lap_ptr, lap_idx,
                    lap_val, obs, bufs[ch], fp, ip, h, tau, clearance, in_zone, force)  # fmt: skip


@_jit
def _control(force, gamma, ip, u):
    """Eq. 19 with a Table 1 controller, into ``u``."""
    n, d = force.shape
    s_code, phi_code, direction = ip[2], ip[3], ip[4]
    for i in range(n):
        if direction == 0:
            for a in range(d):
                z = force[i, a]
                u[i, a] = gamma[i] * _shape_s(z, s_code) * _shape_phi(abs(z), phi_code)
        else:
            norm = _norm(force[i])
            scale = 0.0
            if norm > 0:
                scale = _shape_s(norm, s_code) * _shape_phi(norm, phi_code) / norm
            for a in range(d):
                u[i, a] = gamma[i] * scale * force[i, a]


@_jit
def _floor(clear, level):
    """The guard's floor for a UAV at clearance ``clear`` (:func:`simulate.guard_steps`)."""
    return min(level, max(clear, 0.0)) - GUARD_SLACK


@_jit
def _guard(x, dx, clear, level, obs, cell, buf):
    """One UAV's step shortened as :func:`swarmfield.simulate.guard_steps` does."""
    length = _norm(dx)
    floor = _floor(clear, level)
    if length <= clear - floor:
        return
    travelled = 0.0
    for _ in range(GUARD_ITERATIONS):
        here = (x + travelled * (dx / length)).reshape(1, x.shape[0])
        room = _clearance(here, 0, obs, cell, buf) - floor
        moving = room > 1e-12 * (1.0 + length)
        travelled = min(travelled + max(room, 0.0), length)
        if not (moving and travelled < length):
            break
    scale = travelled / length if length > 0 else 0.0
    for a in range(dx.shape[0]):
        dx[a] = dx[a] * scale


@_jit
def _overlaps(X, radii, reach, before, X_before):
    """New body overlaps at ``X`` (pairs not overlapping at ``X_before``) and the first pair
    overlapping now, as in :class:`swarmfield.collisions.BodyContacts`."""
    n = X.shape[0]
    order = np.argsort(X[:, 0])
    new = 0
    first_i, first_j = -1, -1
    for p in range(n):
        i0 = order[p]
        for q in range(p + 1, n):
            j0 = order[q]
            if X[j0, 0] - X[i0, 0] > reach:
                break
            i, j = min(i0, j0), max(i0, j0)
            gap = _norm(X[i] - X[j]) - radii[i] - radii[j]
            if gap < 0:
                if first_i < 0 or (i, j) < (first_i, first_j):
                    first_i, first_j = i, j
                was = before and _norm(X_before[i] - X_before[j]) - radii[i] - radii[j] < 0
                if not was:
                    new += 1
    return new, first_i, first_j


@_jit
def _run(X, goal, offsets, lap_ptr, lap_idx, lap_val, obs, fp, ip,
         gamma, h, tau, radii, v_max, a_max, lo, hi, path, V, smoothed, inside_before, crossed,
         X_before, counters, reals, rec_k, rec_X, rec_u, rec_force, rec_goals, rec_zone,
         k_stop):  # fmt: skip
    """Steps from ``counters[0]`` until a stop or step ``k_stop``; state arrays change in
    place. ``counters``: step, frames kept, obstacle entries, body entries, stop code, two
    details, whether smoothing and bodies have a past; ``reals``: smallest clearance, the
    deviation at the stop."""
    n, d = X.shape
    dt, tol, alpha, max_step, min_clear = fp[5], fp[6], fp[7], fp[8], fp[9]
    max_steps, record_every, stop_on_hit, limit_v, limit_a = ip[5], ip[6], ip[7], ip[8], ip[9]
    reach = 2.0 * radii.max() if n > 0 else 0.0
    goals = np.empty((n, d))
    clearance = np.empty(n)
    in_zone = np.empty(n, dtype=np.bool_)
    resultant = np.empty((n, d))
    u = np.empty((n, d))
    n_obst = obs[1].shape[0] + obs[2].shape[0]
    bufs = np.empty((ip[11], max(n_obst, 1)), dtype=np.int64)
    buf = bufs[0]
    cell = np.zeros(3, dtype=np.int64)
    level = min_clear + radii
    while counters[0] < k_stop:
        k = counters[0]
        _field(X, goal, offsets, lap_ptr, lap_idx, lap_val, obs, bufs, fp, ip, h, tau, goals,
               clearance, in_zone, resultant)  # fmt: skip
        if ip[0] == 1:  # eq. 17
            if counters[7] == 0:
                smoothed[:] = resultant
                counters[7] = 1
            else:
                smoothed[:] = alpha * smoothed + (1.0 - alpha) * resultant
        else:
            smoothed[:] = resultant
        _control(smoothed, gamma, ip, u)
        for i in range(n):
            if limit_v:
                _limit(u[i], v_max[i])
            if limit_a:
                change = u[i] - V[i]
                _limit(change, a_max[i] * dt)
                V[i] = V[i] + change
                u[i] = V[i]
        new, pi, pj = 0, -1, -1
        if reach > 0:
            new, pi, pj = _overlaps(X, radii, reach, counters[8] == 1, X_before)
            X_before[:] = X
            counters[8] = 1
        counters[3] += new
        any_hit = False
        first_hit = -1
        deviation2 = 0.0
        finite = True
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
        elif k >= max_steps:
            status = TIMEOUT
        elif not finite:
            status = BAD_VELOCITY
        if status != RUNNING or k % record_every == 0:
            f = counters[1]
            rec_k[f] = k
            rec_X[f] = X
            rec_u[f] = u
            rec_force[f] = smoothed
            rec_goals[f] = goals
            rec_zone[f] = in_zone
            counters[1] = f + 1
        if status != RUNNING:
            counters[4] = status
            reals[1] = deviation
            return
        dX = dt * u
        big = 0.0
        for i in range(n):
            if max_step > 0:
                _limit(dX[i], max_step)
            # Most steps are shorter than the room they have: tested here, the guard's call
            # (not inlined, so costly) is made only for the others.
            if min_clear >= 0 and _norm(dX[i]) > clearance[i] - _floor(clearance[i], level[i]):
                _guard(X[i], dX[i], clearance[i], level[i], obs, cell, buf)
            for a in range(d):
                big = max(big, abs(dX[i, a]))
        least = clearance.min() if n > 0 else np.inf
        for i in range(n):
            crossed[i] = False
        if n_obst > 0 and not big * np.sqrt(d) < least:
            for i in range(n):
                step2 = 0.0
                for a in range(d):
                    step2 += dX[i, a] * dX[i, a]
                if step2 >= clearance[i] * clearance[i] and clearance[i] > 0:
                    end = X[i] + dX[i]
                    if _crossed(X[i], end, obs) and (
                        _clearance(end.reshape(1, d), 0, obs, cell, buf) > 0
                    ):
                        crossed[i] = True
                        counters[2] += 1
                        reals[0] = min(reals[0], 0.0)
        X += dX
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
            path[i] += _norm(dX[i])


def obstacle_arrays(scenario: Scenario) -> tuple[np.ndarray, ...]:
    """The still circles and boxes of ``scenario`` as the kernel's tuple: circle centres and
    radii, box centres, half sizes, lows and highs, then the grid (:func:`grid`)."""
    from swarmfield import geometry

    d, rho0 = scenario.dim, scenario.planner.rho0
    world = scenario.world
    circles = [s for s in world.shapes if isinstance(s, geometry.Circles)]
    boxes = [s for s in world.shapes if isinstance(s, geometry.Boxes)]
    cc = np.vstack([s.centers for s in circles]) if circles else np.zeros((0, d))
    cr = np.concatenate([s.radii for s in circles]) if circles else np.zeros(0)
    lows = np.vstack([s.lows for s in boxes]) if boxes else np.zeros((0, d))
    highs = np.vstack([s.highs for s in boxes]) if boxes else np.zeros((0, d))
    bc, bh = (lows + highs) / 2, (highs - lows) / 2
    centres = np.vstack([cc, bc])
    radii = np.concatenate([cr, np.sqrt(np.add.reduce(bh * bh, axis=-1))])
    m = centres.shape[0]
    culled = m >= 2 and scenario.n * m > geometry.DENSE_PAIRS
    return (cc, cr, bc, bh, lows, highs, *grid(centres, radii, rho0, culled))


#: Most grid cells per obstacle; a sparser grid has wider cells.
CELLS_PER_OBSTACLE = 4


def grid(
    centres: np.ndarray, radii: np.ndarray, rho0: float, culled: bool
) -> tuple[np.ndarray, ...]:
    """A uniform grid of the obstacles' bounding spheres (centre binned): origin, cells per
    axis (three, the last 1 in 2D), CSR cell starts and obstacle indices (ascending in each
    cell), and ``[cell size, largest radius, in use]``. Cells are at least
    ``rho0`` plus the largest radius wide, so the 3^d cells around a UAV hold every obstacle
    within ``rho0`` of it; at most :data:`CELLS_PER_OBSTACLE` cells per obstacle."""
    m, d = centres.shape
    origin = np.zeros(3)
    dims = np.ones(3, dtype=np.int64)
    if not culled:
        empty = np.zeros(1, dtype=np.int64)
        return origin, dims, empty, empty, np.array([1.0, 0.0, 0.0])
    r_max = float(radii.max())
    h = rho0 + r_max
    origin[:d] = centres.min(axis=0)
    span = centres.max(axis=0) - origin[:d]
    while True:
        dims[:d] = np.floor(span / h).astype(np.int64) + 1
        if dims.prod() <= max(64, CELLS_PER_OBSTACLE * m):
            break
        h *= 2.0
    cell = np.floor((centres - origin[:d]) / h).astype(np.int64)
    cell = np.minimum(cell, dims[:d] - 1)
    padded = np.zeros((m, 3), dtype=np.int64)
    padded[:, :d] = cell
    flat = (padded[:, 0] * dims[1] + padded[:, 1]) * dims[2] + padded[:, 2]
    items = np.argsort(flat, kind="stable").astype(np.int64)
    start = np.searchsorted(flat[items], np.arange(dims.prod() + 1)).astype(np.int64)
    return origin, dims, start, items, np.array([h, r_max, 1.0])


@dataclass
class _Run:
    """One scenario's state in the kernel: its argument tuple (arrays changed in place) and
    what turns it into a :class:`Result`."""

    scenario: Scenario
    args: tuple
    rec: dict[str, np.ndarray]
    max_steps: int

    @property
    def counters(self) -> np.ndarray:
        return self.args[COUNTERS]

    @property
    def running(self) -> bool:
        return int(self.counters[4]) == RUNNING


#: Where the path lengths, the counters and the reals are in the kernel's argument tuple.
PATH, COUNTERS, REALS = 17, 23, 24


def _prepare(scenario: Scenario, threads: bool = True) -> _Run:
    """The kernel's arguments for ``scenario``, recording arrays allocated at their final
    size. ``threads=False`` keeps each step's field on one thread (a batch runs its
    scenarios on the threads instead)."""
    check(scenario)
    sim, p = scenario.sim, scenario.planner
    X = scenario.start.copy()
    n, d = X.shape
    f = scenario.formation_model
    lap = f.laplacian
    obs = obstacle_arrays(scenario)
    c = scenario.controller
    aapf = p.name == "aapf"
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
            int(c.mode == "direction"),
            max_steps,
            sim.record_every,
            int(sim.collision == "stop"),
            int(v_max is not None),
            int(a_max is not None),
            PARALLEL_FROM if threads else np.iinfo(np.int64).max,
            CHUNKS_PER_THREAD * numba.get_num_threads() if threads else 1,
        ],
        dtype=np.int64,
    )
    frames = max_steps // sim.record_every + 2
    rec = {
        "k": np.empty(frames, dtype=np.int64),
        "X": np.empty((frames, n, d)),
        "u": np.empty((frames, n, d)),
        "force": np.empty((frames, n, d)),
        "goals": np.empty((frames, n, d)),
        "in_zone": np.empty((frames, n), dtype=bool),
    }
    lo, hi = scene_box(scenario)
    path = np.zeros(n)
    V, smoothed, X_before = np.zeros((n, d)), np.zeros((n, d)), np.zeros((n, d))
    inside_before = np.zeros(n, dtype=bool)
    crossed = np.zeros(n, dtype=bool)
    counters = np.zeros(9, dtype=np.int64)
    reals = np.array([np.inf, np.nan])
    args = (
        X, f.goal, f.offsets, lap.indptr.astype(np.int64), lap.indices.astype(np.int64),
        lap.data.astype(float), obs, fp, ip, scenario.gamma,
        scenario.per_uav("h") if aapf else np.zeros(n),
        scenario.per_uav("tau") if aapf else np.zeros(n), scenario.radius,
        np.zeros(n) if v_max is None else v_max, np.zeros(n) if a_max is None else a_max,
        lo, hi, path, V, smoothed, inside_before, crossed, X_before, counters, reals,
        rec["k"], rec["X"], rec["u"], rec["force"], rec["goals"], rec["in_zone"],
    )  # fmt: skip
    assert args[PATH] is path and args[COUNTERS] is counters and args[REALS] is reals
    return _Run(scenario, args, rec, max_steps)


def _result(run: _Run, wall: float) -> Result:
    """The :class:`Result` of a run the kernel has stopped."""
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
    elif code == TIMEOUT:
        status, message = describe_stop("timeout", t, k, t_max=sim.t_max, deviation=float(reals[1]))
    else:
        status, message = describe_stop("velocity" if code == BAD_VELOCITY else "blew_up", t, k)
    times = np.array([round(s * sim.dt, 12) for s in rec["k"][:kept].tolist()])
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
        events=[],
        wall_time_s=wall,
        engine="compiled",
    )


def _pauses(max_steps: int, progress: bool) -> list[int]:
    """The steps to pause at: where the numpy loop reports progress, then the last step."""
    if not progress or max_steps <= 0:
        return [max_steps + 1]
    j = np.arange(1, PROGRESS_STEPS + 1)
    return [*np.unique(-(-j * max_steps // PROGRESS_STEPS)).tolist(), max_steps + 1]


def simulate_compiled(
    scenario: Scenario, progress: Callable[[float], None] | None = None
) -> Result:
    """Run ``scenario`` in the compiled engine; the same :class:`Result` as
    :func:`swarmfield.simulate.simulate` gives (see the module docstring for what it covers).

    Raises
    ------
    MissingExtraError
        numba is not installed.
    ScenarioError
        The scenario needs something the engine does not compile (:func:`unsupported`).
    """
    wall0 = time.perf_counter()
    run = _prepare(scenario)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore", under="ignore"):
        for stop in _pauses(run.max_steps, progress is not None):
            _run(*run.args, stop)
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


def _alone(scenario: Scenario, stop_flag: threading.Event) -> Result | None:
    """One run of a batch, on the calling thread: prepared, stepped to its stop
    :data:`BATCH_PAUSE_UAV_STEPS` UAV-steps at a time (the kernel releases the GIL, so runs
    on other threads step meanwhile) and trimmed to its recorded frames. Gives up between two
    pauses once ``stop_flag`` is set (``None`` if it was set before the run began)."""
    if stop_flag.is_set():
        return None
    wall0 = time.perf_counter()
    run = _prepare(scenario, threads=False)
    pause = max(1, BATCH_PAUSE_UAV_STEPS // max(scenario.n, 1))
    stop = 0
    with np.errstate(over="ignore", invalid="ignore", divide="ignore", under="ignore"):
        while run.running and stop <= run.max_steps and not stop_flag.is_set():
            stop = min(stop + pause, run.max_steps + 1)
            _run(*run.args, stop)
    return _result(run, time.perf_counter() - wall0)


def simulate_batch(
    scenarios: Sequence[Scenario], progress: Callable[[int], None] | None = None
) -> list[Result]:
    """Run many scenarios the compiled engine covers side by side on the threads of one
    process; each result equals :func:`simulate_compiled`'s for the same scenario.

    Every scenario is checked first; then ``numba.get_num_threads()`` threads each take the
    next scenario, prepare its state, step it to its stop in the compiled kernel (which
    releases the GIL) and trim its recording, so only as many full-size recordings exist at
    once as there are threads. A run's field stays on its thread. The kernel returns to
    Python every :data:`BATCH_PAUSE_UAV_STEPS` UAV-steps, where Ctrl-C stops the batch.
    ``progress`` is told how many runs have finished, as each does; a result's
    ``wall_time_s`` is the time its own preparation and steps took.

    Raises
    ------
    MissingExtraError
        numba is not installed.
    ScenarioError
        A scenario needs something the engine does not compile (:func:`unsupported`).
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
