"""The safety filter of [`swarmfield.method.safety`][] (``planner.safety``) for the compiled
engine, numba-compiled.

The same barriers in the same order as
[`SafetyFilter.barriers`][swarmfield.method.safety.SafetyFilter.barriers] (each UAV's obstacle
elements kind by kind, circles, boxes, then every polygon's edges, then its pairs by the other
UAV's index), the nearest ``max_barriers`` kept as a stable sort keeps them (here by insertion
while they are found, so nothing is allocated), and the programme itself,
[`project_into`][swarmfield.method.safety.project_into]: numpy's own functions, compiled as
they are (numba's ``register_jitable``), so both engines choose the same velocity to the bit.

State that lasts from step to step travels as one tuple ([`state`][]): the reals and integers
of the section, the velocities the filter returned last, each UAV's infeasible flag and the
``safety_infeasible`` events (UAV, step).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from swarmfield.engine.compiled.fields import _parallel, _prange, fly, limit
from swarmfield.engine.compiled.motion import TIMES, _shift
from swarmfield.engine.compiled.shapes import (
    BOX,
    CELL,
    CIRC,
    EDGE,
    GRID_ON,
    GRIDF,
    GRIDI,
    PPTR,
    R_MAX,
    STARTS,
    box_normal,
    box_rho,
    cell_items,
    cell_of,
    centre_gap,
    circle_normal,
    edge_gap,
    inline,
    jit,
    lean,
    n_obstacles,
    norm,
    poly_inside,
    poly_rho,
    sort_small,
)
from swarmfield.method import safety as spec

try:
    from numba.extending import register_jitable
except ImportError:  # pragma: no cover - exercised where the extra is absent
    register_jitable = None

if TYPE_CHECKING:
    from swarmfield.model.scenario import Scenario

#: Positions in the state tuple: reals, integers, last velocities ``(n, d)``, infeasible
#: flags ``(n,)``, events ``(rows, 2)`` (UAV, step).
REALS, INTS, LAST, INFEASIBLE, EVENTS = range(5)
#: Positions in the reals: ``gamma``, ``margin``, ``brake``, ``reach`` (negative: derived).
GAMMA, MARGIN, BRAKE, REACH = range(4)
#: Positions in the integers: on, ``max_barriers``, events so far.
ON, KEEP, N_EVENTS = range(3)


def state(scenario: Scenario, rows: int) -> tuple[np.ndarray, ...]:
    """The filter's state for ``scenario`` at ``t = 0``, with room for ``rows`` events (off,
    and one empty event row, without ``planner.safety``)."""
    spec = scenario.planner.safety
    n, d = scenario.n, scenario.dim
    if spec is None:
        reals = np.zeros(4)
        ints = np.zeros(3, dtype=np.int64)
        rows = 1
    else:
        reach = -1.0 if spec.reach is None else float(spec.reach)
        reals = np.array([spec.gamma, spec.margin, spec.brake, reach])
        ints = np.array([1, spec.max_barriers, 0], dtype=np.int64)
    return (
        reals, ints, np.zeros((n, d)), np.zeros(n, dtype=np.bool_),
        np.zeros((rows, 2), dtype=np.int64),
    )  # fmt: skip


def full(sf: tuple[np.ndarray, ...], n: int) -> bool:
    """Whether a step of ``n`` UAVs could find no room for its events."""
    return bool(sf[INTS][ON]) and sf[INTS][N_EVENTS] + n > sf[EVENTS].shape[0]


def grown(sf: tuple[np.ndarray, ...]) -> tuple[np.ndarray, ...]:
    """``sf`` with twice the room for events."""
    ev = sf[EVENTS]
    return (*sf[:EVENTS], np.concatenate([ev, np.zeros_like(ev)]))


def events(sf: tuple[np.ndarray, ...], dt: float) -> list[dict[str, Any]]:
    """The ``safety_infeasible`` events of a run, as the numpy filter records them."""
    ev = sf[EVENTS]
    return [
        {"kind": "safety_infeasible", "uav": int(ev[r, 0]) + 1, "t": round(int(ev[r, 1]) * dt, 12)}
        for r in range(int(sf[INTS][N_EVENTS]))
    ]


@jit
def scratch(n, d, keep, m, chunks):
    """Scratch of [`step`][]: the kept barriers' gaps ``(n, keep)``, rows ``(n, keep, d)``,
    bounds ``(n, keep)`` and counts ``(n,)``; the obstacles' velocities ``(m, d)``; then, one
    per chunk of UAVs (``chunks``, for the threads), an obstacle buffer, a grid cell, the
    filter's vectors ``(4, d)`` (rows named below), the programme's three arrays
    ([`programme_scratch`][swarmfield.method.safety.programme_scratch]), shifted bounds
    ``(keep,)`` and a UAV buffer ``(n,)``; each UAV's answer (whether a safe velocity
    exists); the five arrays of the UAVs' grid (``_bin``)."""
    return (
        np.empty((n, keep)), np.empty((n, keep, d)), np.empty((n, keep)),
        np.zeros(n, dtype=np.int64), np.zeros((max(m, 1), d)),
        np.zeros((chunks, max(m, 1)), dtype=np.int64), np.zeros((chunks, 3), dtype=np.int64),
        np.zeros((chunks, 4, d)), np.zeros((chunks, 5 + d, d)), np.zeros((chunks, 10, 3)),
        np.zeros((chunks, 3), dtype=np.int64), np.zeros((chunks, keep)),
        np.zeros((chunks, n), dtype=np.int64), np.zeros(n, dtype=np.bool_),
        np.zeros(4), np.ones(3, dtype=np.int64), np.zeros(n, dtype=np.int64),
        np.zeros(n, dtype=np.int64), np.zeros(max(64, 4 * n) + 1, dtype=np.int64),
    )  # fmt: skip


#: Rows of the filter's own vectors (the programme has its own, `spec.programme_scratch`).
U0, ROW, OUT, GAP = range(4)

# The programme is numpy's own code (written one number at a time for this), compiled into
# each caller: the same arithmetic, so the same velocity to the bit.
if register_jitable is not None:
    for _fn in spec.PROGRAMME:
        register_jitable(_fn)
project = lean(spec.project_into)
_feasible, _slack_scale = inline(spec.feasible), inline(spec.slack_scale)


@inline
def _insert(top_h, top_a, top_b, count, i, keep, h, factor, vec, bound):
    """Barrier ``factor * vec . u <= bound`` at gap ``h`` into UAV ``i``'s nearest ``keep``,
    after every kept one with a gap no larger (a stable sort's order)."""
    c = count[i]
    pos = c
    while pos > 0 and top_h[i, pos - 1] > h:
        pos -= 1
    if pos >= keep:
        return
    last = min(c, keep - 1)
    for q in range(last, pos, -1):
        top_h[i, q] = top_h[i, q - 1]
        top_b[i, q] = top_b[i, q - 1]
        for a in range(vec.shape[0]):
            top_a[i, q, a] = top_a[i, q - 1, a]
    top_h[i, pos] = h
    top_b[i, pos] = bound
    for a in range(vec.shape[0]):
        top_a[i, pos, a] = factor * vec[a]
    count[i] = min(c + 1, keep)


@inline
def _rate(h, gamma, brake, a):
    """``beta(h)`` ([`SafetyFilter._rate`][swarmfield.method.safety.SafetyFilter._rate]);
    ``a`` negative without ``a_max``."""
    rate = gamma * h
    if a >= 0:
        rate = min(rate, np.sqrt(2.0 * brake * a * max(h, 0.0)))
    return rate


@inline
def _dot_v(normal, v_obs, j):
    """``normal . v_obs[j]``, summed in axis order."""
    s = 0.0
    for a in range(normal.shape[0]):
        s += normal[a] * v_obs[j, a]
    return s


@inline
def _near_cells(X, i, gridf, gridi, cell, far, buf):
    """The obstacles of the grid cells around ``cell`` (``X[i]``'s) that come within ``far``
    of ``X[i]`` (the box of each cell measured), into ``buf``; how many (in cell order)."""
    d = X.shape[1]
    size = gridf[CELL]
    rings = int(far / size) + 1
    dims = gridi[:STARTS]
    slack = 1e-9 * (1.0 + far + size)  # for centres binned a rounding off their cell's box
    for a in range(d):
        slack += 1e-9 * abs(X[i, a])
    far2 = (far + slack) * (far + slack)
    count = 0
    for x in range(max(cell[0] - rings, 0), min(cell[0] + rings, dims[0] - 1) + 1):
        for y in range(max(cell[1] - rings, 0), min(cell[1] + rings, dims[1] - 1) + 1):
            for z in range(max(cell[2] - rings, 0), min(cell[2] + rings, dims[2] - 1) + 1):
                box2 = 0.0  # the squared distance from X[i] to the cell's box
                for a in range(d):
                    c = x if a == 0 else (y if a == 1 else z)
                    low = gridf[a] + c * size
                    q = max(low - X[i, a], X[i, a] - (low + size), 0.0)
                    box2 += q * q
                if box2 > far2:
                    continue
                count = cell_items(gridi, (x * dims[1] + y) * dims[2] + z, buf, count)
    return count


@inline
def _obstacle_rows(X, i, obs, v_obs, reach, radii, a_max, limit_a, sr, top, buf, cell, normal):
    """UAV ``i``'s obstacle barriers (every element within ``reach``) into ``top``."""
    top_h, top_a, top_b, count = top
    gamma, margin, brake = sr[GAMMA], sr[MARGIN], sr[BRAKE]
    keep = top_h.shape[1]
    d = X.shape[1]
    a_i = a_max[i] if limit_a else -1.0
    circ, box, edge, ptr = obs[CIRC], obs[BOX], obs[EDGE], obs[PPTR]
    gridf, gridi = obs[GRIDF], obs[GRIDI]
    mc, mb = circ.shape[0], box.shape[1]
    outside = True
    if gridf[GRID_ON] != 0.0:
        cell[:] = 0
        cell_of(X, i, gridf, cell)
        outside = False
        for a in range(3):
            outside = outside or cell[a] < 0 or cell[a] >= gridi[a]
    if outside:
        found = mc + mb
        for j in range(found):
            buf[j] = j
    else:  # the cells whose obstacles' centres can be within reach plus the largest radius
        found = _near_cells(X, i, gridf, gridi, cell, reach + gridf[R_MAX], buf)
    kept = 0  # those within reach, then in the order numpy visits them
    for e in range(found):
        j = buf[e]
        if j < mc:
            s2 = 0.0
            for a in range(d):
                g = X[i, a] - circ[j, a]
                s2 += g * g
            far = (reach + circ[j, d]) * (1.0 + 1e-9)
            if s2 > far * far:  # surely beyond reach, without the square root
                continue
            rho = np.sqrt(s2) - circ[j, d]
        else:
            rho = box_rho(X, i, box, j - mc)
        if rho < reach:
            buf[kept] = j
            kept += 1
    if not outside:
        sort_small(buf, kept)
    for e in range(kept):
        j = buf[e]
        if j < mc:
            rho = centre_gap(X, i, circ, j) - circ[j, d]
            circle_normal(X, i, circ, j, centre_gap(X, i, circ, j), normal)
        else:
            rho = box_rho(X, i, box, j - mc)
            box_normal(X, i, box, j - mc, normal)
        h = rho - radii[i] - margin
        bound = _rate(h, gamma, brake, a_i) - _dot_v(normal, v_obs, j)
        _insert(top_h, top_a, top_b, count, i, keep, h, -1.0, normal, bound)
    for p in range(ptr.shape[0] - 1):
        if not poly_rho(X, i, edge, ptr, p) < reach:
            continue
        sign = -1.0 if poly_inside(X, i, edge, ptr, p) else 1.0
        for e in range(ptr[p], ptr[p + 1]):
            d2, g0, g1 = edge_gap(X, i, edge, e)
            if not d2 < reach * reach:
                continue
            dist = np.sqrt(d2)
            normal[0] = sign * (g0 / dist) if dist > 0 else 0.0
            normal[1] = sign * (g1 / dist) if dist > 0 else 0.0
            h = sign * dist - radii[i] - margin
            bound = _rate(h, gamma, brake, a_i) - _dot_v(normal, v_obs, mc + mb + p)
            _insert(top_h, top_a, top_b, count, i, keep, h, -1.0, normal, bound)


@inline
def _bin(X, reach, bins):
    """The UAVs binned in a grid of cells at least ``reach`` wide over their bounding box
    (rebuilt each step; wider cells where more than the room for cells would be needed),
    as a counting sort: ``bins`` holds the origin and cell width, the cells per axis, each
    UAV's cell, the UAVs by cell (by index within one) and each cell's first."""
    bf, bi, key, order, starts = bins
    n, d = X.shape
    for a in range(3):
        bf[a], bi[a] = 0.0, 1
    for a in range(d):
        lo = np.inf
        for i in range(n):
            lo = min(lo, X[i, a])
        bf[a] = lo
    size = reach
    while True:
        cells = 1
        for a in range(d):
            hi = -np.inf
            for i in range(n):
                hi = max(hi, X[i, a])
            bi[a] = np.int64((hi - bf[a]) / size) + 1
            cells *= bi[a]
        if cells < starts.shape[0]:
            break
        size *= 2.0
    bf[3] = size
    starts[: cells + 1] = 0
    for i in range(n):
        c = 0
        for a in range(3):
            c = c * bi[a] + (np.int64((X[i, a] - bf[a]) / size) if a < d else 0)
        key[i] = c
        starts[c + 1] += 1
    for c in range(cells):
        starts[c + 1] += starts[c]
    for i in range(n):  # ascending i, so each cell's UAVs stay in index order
        order[starts[key[i]]] = i
        starts[key[i]] += 1
    for c in range(cells, 0, -1):
        starts[c] = starts[c - 1]
    starts[0] = 0


@inline
def _neighbours(X, i, reach, bins, out):
    """The UAVs other than ``i`` whose centres are at most ``reach`` from it (as
    [`pairs_within`][swarmfield.model.bodies.pairs_within]), ascending, into ``out``; how
    many."""
    bf, bi, _, order, starts = bins
    d = X.shape[1]
    found = 0
    c0 = np.int64((X[i, 0] - bf[0]) / bf[3])
    c1 = np.int64((X[i, 1] - bf[1]) / bf[3])
    c2 = np.int64((X[i, 2] - bf[2]) / bf[3]) if d > 2 else 0
    for x in range(max(c0 - 1, 0), min(c0 + 1, bi[0] - 1) + 1):
        for y in range(max(c1 - 1, 0), min(c1 + 1, bi[1] - 1) + 1):
            for z in range(max(c2 - 1, 0), min(c2 + 1, bi[2] - 1) + 1):
                cell = (x * bi[1] + y) * bi[2] + z
                for e in range(starts[cell], starts[cell + 1]):
                    j = order[e]
                    if j == i:
                        continue
                    dist2 = 0.0
                    for a in range(d):
                        dist2 += (X[j, a] - X[i, a]) ** 2
                    if dist2 <= reach * reach:
                        out[found] = j
                        found += 1
    sort_small(out, found)
    return found


@inline
def _pair_rows(me, X, reach, radii, a_max, limit_a, sr, V, top, gap, bins, near):
    """UAV ``me``'s halves of its pairs within ``reach``
    ([`SafetyFilter.barriers`][swarmfield.method.safety.SafetyFilter.barriers]) into
    ``top``, by the other UAV's index (as numpy meets them in the pairs' lexicographic
    order); a pair's figures are computed from its lower index, as numpy computes them."""
    top_h, top_a, top_b, count = top
    gamma, margin, brake = sr[GAMMA], sr[MARGIN], sr[BRAKE]
    keep = top_h.shape[1]
    d = X.shape[1]
    for e in range(_neighbours(X, me, reach, bins, near)):
        i, j = min(me, near[e]), max(me, near[e])
        for a in range(d):
            gap[a] = X[i, a] - X[j, a]
        rho = norm(gap)
        if not rho > 0:  # a coincident pair has no direction to part along
            continue
        D = radii[i] + radii[j] + margin
        rate = gamma * (rho * rho - D * D)
        if limit_a:
            stop = np.sqrt(2 * brake * (a_max[i] + a_max[j]) * max(rho - D, 0))
            rate = min(rate, 2 * rho * stop)
        rel, own = 0.0, 0.0
        for a in range(d):
            rel += gap[a] * (V[i, a] - V[j, a])
            own += gap[a] * V[me, a]
        closing = -2.0 * rel
        half = (rate - closing) / 2.0
        factor = -2.0 if me == i else 2.0
        _insert(top_h, top_a, top_b, count, me, keep, rho - D, factor, gap, factor * own + half)


@inline
def _project(u0, A, b, k, v_max, vw, sq, rows, out):
    """[`project_into`][swarmfield.method.safety.project_into]: most velocities are already
    safe, which is tested here, without the call."""
    if _feasible(u0, A, b, k, v_max, _slack_scale(u0, b, k, v_max)):
        for a in range(u0.shape[0]):
            out[a] = u0[a]
        return True
    return project(u0, A, b, k, v_max, vw, sq, rows, out)


@inline
def _reach(u0, sr, v_max, a_max, radii, limit_v, limit_a, speed):
    """How far an obstacle and another body can be and their barriers still bind
    ([`SafetyFilter._reach`][swarmfield.method.safety.SafetyFilter._reach])."""
    if sr[REACH] >= 0:
        return sr[REACH], sr[REACH]
    n = u0.shape[0]
    own = 0.0
    for i in range(n):
        own = max(own, v_max[i] if limit_v else norm(u0[i]))
    if not limit_v:
        own = 2.0 * own
    a_min, r_max = np.inf, 0.0
    for i in range(n):
        a_min = min(a_min, a_max[i])
        r_max = max(r_max, radii[i])
    obstacles, pairs = 0.0, 0.0
    for pair in range(2):
        closing = own + speed if pair == 0 else 2.0 * own
        gap = closing / sr[GAMMA]
        if limit_a:
            decel = (1.0 + pair) * sr[BRAKE] * a_min
            gap = max(gap, closing * closing / (2.0 * decel))
        if pair == 0:
            obstacles = gap + sr[MARGIN] + r_max
        else:
            pairs = gap + sr[MARGIN] + 2.0 * r_max
    return obstacles, pairs


@lean
def _rows(lo, hi, ch, X, u, radii, v_max, a_max, limit_v, limit_a, dt, obs, clear, reach, apart,
          pairs, sf, scr):  # fmt: skip
    """UAVs ``lo`` to ``hi``'s barriers (obstacles within ``reach``, looked for only where the
    UAV's clearance ``clear`` is not beyond it; with ``pairs`` the other UAVs within ``apart``)
    and safe velocities (into ``u``, each UAV's answer into the scratch), with chunk ``ch``'s
    scratch: each UAV alone, so the chunks may run on any thread in any order."""
    d = X.shape[1]
    sr, V = sf[REALS], sf[LAST]
    top = (scr[0], scr[1], scr[2], scr[3])
    top_a, top_b, count, v_obs = scr[1], scr[2], scr[3], scr[4]
    buf, cell, own = scr[5][ch], scr[6][ch], scr[7][ch]
    vw, sq, rows, sub_b = scr[8][ch], scr[9][ch], scr[10][ch], scr[11][ch]
    near, answer = scr[12][ch], scr[13]
    u0, out, normal = own[U0], own[OUT], own[ROW]
    m = n_obstacles(obs)
    for i in range(lo, hi):
        count[i] = 0
        if m > 0 and not clear[i] > reach * (1.0 + 1e-9) + 1e-12:
            _obstacle_rows(X, i, obs, v_obs, reach, radii, a_max, limit_a, sr, top, buf, cell,
                           normal)  # fmt: skip
        if pairs:
            _pair_rows(i, X, apart, radii, a_max, limit_a, sr, V, top, own[GAP], scr[14:19],
                       near)  # fmt: skip
        if limit_v:
            limit(u[i], v_max[i])
        for a in range(d):
            u0[a] = u[i, a]
        kept = count[i]
        if limit_a:
            for a in range(d):
                out[a] = u0[a] - V[i, a]
            limit(out, a_max[i] * dt)
            for a in range(d):
                u0[a] = V[i, a] + out[a] - V[i, a]  # nominal - V, as numpy computes it
            for r in range(kept):
                s = 0.0
                for a in range(d):
                    s += top_a[i, r, a] * V[i, a]
                sub_b[r] = top_b[i, r] - s
            ok = _project(u0, top_a[i], sub_b, kept, a_max[i] * dt, vw, sq, rows, out)
            for a in range(d):
                u[i, a] = V[i, a] + out[a] if ok else 0.0
        else:
            cap = v_max[i] if limit_v else np.inf
            ok = _project(u0, top_a[i], top_b[i], kept, cap, vw, sq, rows, out)
            for a in range(d):
                u[i, a] = out[a]
        answer[i] = ok


@_parallel
def _chunks(X, u, radii, v_max, a_max, limit_v, limit_a, dt, obs, clear, reach, apart, pairs, sf,
            scr):  # fmt: skip
    """`_rows` over the chunks of ``scr``, in parallel."""
    n = X.shape[0]
    chunks = scr[5].shape[0]
    for ch in _prange(chunks):
        _rows(ch * n // chunks, (ch + 1) * n // chunks, ch, X, u, radii, v_max, a_max, limit_v,
              limit_a, dt, obs, clear, reach, apart, pairs, sf, scr)  # fmt: skip


@lean
def step(k, X, u, radii, v_max, a_max, limit_v, limit_a, dt, obs, mo, clear, sf, scr, parallel):
    """Filter the planner's velocities ``u`` ``(n, d)`` at step ``k`` in place
    ([`SafetyFilter.filter`][swarmfield.method.safety.SafetyFilter.filter]): the safe
    velocity nearest each, braking where none exists (an event at the start of each such
    stretch). ``clear`` holds each UAV's clearance (the field's, to the bit the distances the
    filter measures), so a UAV clear beyond the obstacles' reach skips looking for them; with
    ``parallel``, the UAVs in the chunks of ``scr`` over the threads."""
    n, d = X.shape
    sr, si, V, infeasible, ev = sf
    v_obs = scr[4]
    m = n_obstacles(obs)
    speed = 0.0
    if mo[TIMES].shape[0] > 0:
        t0, t1 = mo[TIMES][k], mo[TIMES][k + 1]
        for j in range(m):
            for a in range(d):
                v_obs[j, a] = (_shift(mo, j, a, t1) - _shift(mo, j, a, t0)) / dt
            speed = max(speed, norm(v_obs[j]))
    else:
        v_obs[:] = 0.0
    reach, apart = _reach(u, sr, v_max, a_max, radii, limit_v, limit_a, speed)
    pairs = n >= 2 and apart > 0
    if pairs:
        _bin(X, apart, scr[14:19])
    if parallel:
        _chunks(X, u, radii, v_max, a_max, limit_v, limit_a, dt, obs, clear, reach, apart, pairs,
                sf, scr)  # fmt: skip
    else:
        _rows(0, n, 0, X, u, radii, v_max, a_max, limit_v, limit_a, dt, obs, clear, reach, apart,
              pairs, sf, scr)  # fmt: skip
    answer, out = scr[13], scr[7][0][OUT]
    for i in range(n):
        ok = answer[i]
        if not ok and not infeasible[i]:
            row = si[N_EVENTS]
            ev[row, 0], ev[row, 1] = i, k
            si[N_EVENTS] = row + 1
        infeasible[i] = not ok
    for i in range(n):  # what the vehicle flies for the command, as numpy's filter returns it
        fly(u, V, i, v_max, a_max, dt, limit_v, limit_a, out)
        for a in range(d):
            V[i, a] = u[i, a]
