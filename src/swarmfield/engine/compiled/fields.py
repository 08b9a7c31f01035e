"""Fields, potentials and controllers for the compiled engine, numba-compiled.

The same formulas as [`swarmfield.method.fields`][] (the specification) in the same order: the
classical repulsion (eq. 9) or the goal-scaled one (eqs. 14-16) and their potentials (eqs. 6
and 12), the goal and consensus attraction (eq. 13, sign corrected) with its potential
(eq. 11), the adaptive gain (eq. 18), the Table 1 controllers (eq. 19) and the UAV-UAV
separation of [`swarmfield.method.fields.separation`][]. Integer and real parameters travel in two
arrays, ``ip`` and ``fp`` (positions named below).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from swarmfield.engine.compiled.shapes import (
    BOX,
    CIRC,
    EDGE,
    GRID_ON,
    GRIDF,
    GRIDI,
    PFIELD,
    PPTR,
    box_normal,
    box_rho,
    cell_of,
    centre_gap,
    circle_normal,
    clearance,
    edge_gap,
    gather,
    inline,
    jit,
    lean,
    norm,
    numba,
    poly_inside,
    poly_normal,
    poly_rho,
    sort_small,
)
from swarmfield.method.fields._pairs import RHO_FLOOR
from swarmfield.method.fields.aapf import GAIN_DELTA, RHO_G_FLOOR
from swarmfield.method.fields.separation import COINCIDENT, GOLDEN

#: Positions in ``fp``.
(K_ATT0, K_REP, RHO0, B, RHO_G, DT, TOL, ALPHA, MAX_STEP, MIN_CLEAR, SEP_RADIUS,
 SEP_GAIN, STALL_FRACTION, STALL_SHARE, APPROACH, BRAKE) = range(16)  # fmt: skip
#: Positions in ``ip``.
(PLANNER, GOAL_ONLY, S_CODE, PHI_CODE, DIRECTION, MAX_STEPS, RECORD_EVERY, STOP_ON_HIT,
 LIMIT_V, LIMIT_A, PARALLEL, CHUNKS, SEPARATION, STALL_WINDOW) = range(14)  # fmt: skip


@inline
def _weights(r_obs, scale, slope, k_rep, rho0_inv, b, planner):
    """One repulsion element at signed distance ``r_obs``: its weights on the unit normal
    and on the unit vector from the target, and its potential (eq. 9 and eq. 6 for ``apf``,
    as [`swarmfield.method.fields.apf.repulsion`][]; eqs. 14-16 and eq. 12 for ``aapf``, as
    [`swarmfield.method.fields.aapf.repulsion`][]); ``rho0_inv`` is ``1 / rho0``; ``scale`` and
    ``slope`` are ``safe**b`` and ``safe**(b - 1)`` of the point's distance ``safe`` to its
    target (`_powers`), computed once a point and only for a point with an element
    within ``rho0`` (two ``pow`` calls an element were 4 % of a trap run)."""
    r = max(r_obs, RHO_FLOOR)
    gap = 1.0 / r - rho0_inv
    if planner == 0:
        return k_rep * gap / r**2, 0.0, 0.5 * k_rep * gap**2
    toward = -0.5 * b * k_rep * gap**2 * slope
    return k_rep * gap / r**2 * scale, toward, 0.5 * k_rep * gap**2 * scale


@inline
def _powers(rel, safe, b, planner, unit):
    """``safe**b`` and ``safe**(b - 1)`` for ``aapf`` (1 and 1 for ``apf``, which has none),
    and the unit vector from the target, ``rel / safe``, into ``unit``: what a point's
    elements share, computed when its first element within ``rho0`` needs them."""
    for a in range(rel.shape[0]):
        unit[a] = rel[a] / safe
    if planner == 0:
        return 1.0, 1.0
    return safe**b, safe ** (b - 1.0)


@inline
def _add(rep, away, normal, toward, unit):
    """``rep += away * normal + toward * unit``, axis by axis."""
    for a in range(rep.shape[0]):
        rep[a] += away * normal[a] + toward * unit[a]


#: Rows of the scratch of [`repulsions`][] ([`scratch`][]): the last ``P[i] - goal``,
#: the unit vector from the target (``(P[i] - goal) / safe``, divided once a point that has
#: an element within ``rho0``), a normal, the two results of [`repulsion_at`][], the
#: growing sum.
SCRATCH_ROWS = 5
REL, UNIT, NORMAL, OUT, ACC = range(SCRATCH_ROWS)


@inline
def scratch(d):
    """Scratch vectors for [`repulsions`][], rows named `REL` ... `ACC`."""
    return np.zeros((SCRATCH_ROWS, d))


@jit
def field_scratch(n, d, chunks, m):
    """Scratch for [`field`][] at ``n`` UAVs in ``d`` dimensions over ``chunks`` chunks
    with ``m`` obstacles: ``X + D``, and per chunk an obstacle buffer, [`scratch`][] and a
    grid cell; a potential per UAV."""
    buffers = np.zeros((chunks, max(m, 1)), dtype=np.int64)
    cells = np.zeros((chunks, 3), dtype=np.int64)
    return np.zeros((n, d)), buffers, np.zeros((chunks, SCRATCH_ROWS, d)), cells, np.zeros(n)


@lean
def _polygon(P, i, edge, ptr, nearest, p, safe, scale, slope, fp, planner, work):
    """Polygon ``p``'s signed distance at ``P[i]`` and its repulsion added into
    ``work[ACC]``: one element at the nearest point with ``polygon_field: nearest``
    (``nearest`` 1) if the polygon is within ``rho0``, else one for each edge within
    ``rho0``, the edges' gaps computed once for both the distance and the elements. Returns
    the signed distance, the potential, and ``scale`` and ``slope`` (`_weights`),
    computed here if an element needed them first."""
    k_rep, rho0, b = fp[K_REP], fp[RHO0], fp[B]
    rho0_inv = 1.0 / rho0
    normal, acc, unit = work[NORMAL], work[ACC], work[UNIT]
    if nearest == 1:
        r_obs = poly_rho(P, i, edge, ptr, p)
        if not r_obs < rho0:
            return r_obs, 0.0, scale, slope
        if scale < 0:
            scale, slope = _powers(work[REL], safe, b, planner, unit)
        poly_normal(P, i, edge, ptr, p, normal)
        away, toward, u = _weights(r_obs, scale, slope, k_rep, rho0_inv, b, planner)
        _add(acc, away, normal, toward, unit)
        return r_obs, u, scale, slope
    inside = poly_inside(P, i, edge, ptr, p)
    sign = -1.0 if inside else 1.0
    least = np.inf  # the nearest edge's squared distance (as poly_rho)
    potential = 0.0
    for e in range(ptr[p], ptr[p + 1]):
        d2, g0, g1 = edge_gap(P, i, edge, e)
        if d2 < least:
            least = d2
        if d2 < rho0**2:
            if scale < 0:
                scale, slope = _powers(work[REL], safe, b, planner, unit)
            dist = np.sqrt(d2)
            normal[0] = sign * (g0 / dist) if dist > 0 else 0.0
            normal[1] = sign * (g1 / dist) if dist > 0 else 0.0
            away, toward, u = _weights(sign * dist, scale, slope, k_rep, rho0_inv, b, planner)
            _add(acc, away, normal, toward, unit)
            potential += u
    dist = np.sqrt(least)
    return (-dist if inside else dist), potential, scale, slope


@lean
def repulsions(P, lo, hi, goals, obs, fp, planner, cell, buf, work, clear, potential, rep):
    """The repulsion at the points ``P[lo..hi-1]`` for UAVs with targets ``goals[0..]`` (row
    ``i - lo`` for point ``i``), summed over the elements within ``rho0`` (obstacles, or a
    polygon's edges with ``polygon_field: edges``) in obstacle order, into row ``i - lo`` of
    ``rep``; each point's clearance and repulsive potential into ``clear`` and ``potential``.
    ``work`` is [`scratch`][]: ``work[REL]`` holds the last ``P[i] - goal``. Circles and
    boxes come from the grid when it is in use, polygons are measured apart.

    The loop over the points is here, written flat with the obstacle arrays taken from the
    tuple once and the distance helpers inlined, because this is where a run's time goes."""
    d = P.shape[1]
    k_rep, rho0, b = fp[K_REP], fp[RHO0], fp[B]
    rho0_inv = 1.0 / rho0
    rel, unit, normal, acc = work[REL], work[UNIT], work[NORMAL], work[ACC]  # acc: the sum
    circ, box, edge, ptr, gridf, gridi = (
        obs[CIRC], obs[BOX], obs[EDGE], obs[PPTR], obs[GRIDF], obs[GRIDI]
    )  # fmt: skip
    nearest = obs[PFIELD][0]
    culled = gridf[GRID_ON] != 0.0
    mc = circ.shape[0]
    n_poly = ptr.shape[0] - 1
    for i in range(lo, hi):
        row = i - lo
        for a in range(d):
            rel[a] = P[i, a] - goals[row, a]
            acc[a] = 0.0
        safe = max(norm(rel), RHO_G_FLOOR)
        scale, slope = -1.0, 1.0  # safe**b and safe**(b - 1), once an element needs them
        count = mc + box.shape[1]  # every one, in order, without the grid
        if culled:  # the 3^d cells around the point, ascending (the order of the numpy sums)
            cell[:] = 0
            cell_of(P, i, gridf, cell)
            count = gather(gridi, cell, -1, buf)
            sort_small(buf, count)
        u_rep = 0.0
        best = np.inf
        for e in range(count):
            j = buf[e] if culled else e
            gap = 0.0
            if j < mc:  # the centre's distance, for the normal too
                gap = centre_gap(P, i, circ, j)
                r_obs = gap - circ[j, d]
            else:
                r_obs = box_rho(P, i, box, j - mc)
            best = min(best, r_obs)
            if r_obs < rho0:
                if scale < 0:
                    scale, slope = _powers(work[REL], safe, b, planner, unit)
                if j < mc:
                    circle_normal(P, i, circ, j, gap, normal)
                else:
                    box_normal(P, i, box, j - mc, normal)
                away, toward, u = _weights(r_obs, scale, slope, k_rep, rho0_inv, b, planner)
                _add(acc, away, normal, toward, unit)
                u_rep += u
        for p in range(n_poly):
            r_obs, u, scale, slope = _polygon(P, i, edge, ptr, nearest, p, safe, scale, slope,
                                              fp, planner, work)  # fmt: skip
            best = min(best, r_obs)
            u_rep += u
        if best >= rho0 and culled:  # none within rho0: the nearest is farther
            best = clearance(P, i, obs, cell, buf)
        for a in range(d):
            rep[row, a] = acc[a]
        clear[row] = best
        potential[row] = u_rep


@lean
def repulsion_at(P, i, goal, obs, fp, planner, cell, buf, work, rep):
    """[`repulsions`][] at the one point ``P[i]`` with target ``goal``, into ``rep``;
    returns the point's clearance and the repulsive potential."""
    d = P.shape[1]
    out = work[OUT]
    repulsions(P, i, i + 1, goal.reshape(1, d), obs, fp, planner, cell, buf, work, out[0:1],
               out[1:2], rep.reshape(1, d))  # fmt: skip
    return out[0], out[1]


@inline
def gain(in_zone, rho_g, h_i, tau_i, fp, ip):
    """The goal term's gain (eq. 18 for ``aapf``, ``k_att0`` for ``apf``) and the consensus
    term's (``k_att0`` with ``adaptive_gain: goal``)."""
    k0 = fp[K_ATT0]
    if ip[PLANNER] == 0:
        return k0, k0
    if in_zone:
        k = k0
    elif rho_g < fp[RHO_G]:
        k = h_i * k0
    else:
        k = tau_i * k0 / (rho_g + GAIN_DELTA)
    return k, (k0 if ip[GOAL_ONLY] else k)


@inline
def consensus(Y, i, a, lap_ptr, lap_idx, lap_val, keep, cut):
    """Row ``i``, axis ``a`` of ``L Y`` (eq. 13), with the links whose entries ``keep`` is
    false removed (and the degree lowered) when ``cut`` (as
    [`Formation.laplacian_without`][swarmfield.model.formation.Formation.laplacian_without])."""
    total = 0.0
    if not cut:
        for e in range(lap_ptr[i], lap_ptr[i + 1]):
            total += lap_val[e] * Y[lap_idx[e], a]
        return total
    degree = 0.0
    for e in range(lap_ptr[i], lap_ptr[i + 1]):
        if lap_idx[e] != i and keep[e]:
            degree -= lap_val[e]
    for e in range(lap_ptr[i], lap_ptr[i + 1]):
        j = lap_idx[e]
        if j == i:
            total += degree * Y[i, a]
        elif keep[e]:
            total += lap_val[e] * Y[j, a]
    return total


@inline
def _field_rows(lo, hi, X, Y, goals, lap, keep, cut, obs, buf, work, cell, potential, fp, ip, h,
                tau, clearance_out, in_zone, att, rep_out, force):  # fmt: skip
    """[`field`][] for the UAVs ``lo..hi-1``, with the scratch of one chunk."""
    d = X.shape[1]
    lap_ptr, lap_idx, lap_val = lap
    planner = ip[PLANNER]
    repulsions(X, lo, hi, goals[lo:hi], obs, fp, planner, cell, buf, work, clearance_out[lo:hi],
               potential[lo:hi], rep_out[lo:hi])  # fmt: skip
    rel = work[REL]
    for i in range(lo, hi):
        in_zone[i] = clearance_out[i] < fp[RHO0]
        for a in range(d):
            rel[a] = X[i, a] - goals[i, a]
        k, c = gain(in_zone[i], norm(rel), h[i], tau[i], fp, ip)
        for a in range(d):
            pull = 0.0
            if planner == 1:
                pull = consensus(Y, i, a, lap_ptr, lap_idx, lap_val, keep, cut)
            att[i, a] = -k * rel[a] - c * pull
            force[i, a] = att[i, a] + rep_out[i, a]


@inline
def targets(X, goal, offsets, following, trail_point, goals):
    """Virtual targets (eq. 2) into ``goals``: the leader's goal, else ``X_1 - D_i``, or the
    trail point of a follower that follows the leader's trail."""
    n, d = X.shape
    for i in range(n):
        for a in range(d):
            if following[i]:
                goals[i, a] = trail_point[i, a]
            else:
                goals[i, a] = X[0, a] - offsets[i, a] if i > 0 else goal[a]


@inline
def field(X, offsets, lap, keep, cut, obs, scr, fp, ip, h, tau, goals, clearance_out, in_zone,
          att, rep, force):  # fmt: skip
    """The attraction, the repulsion and their sum, the resultant (eq. 10), at ``X`` into
    ``att``, ``rep`` and ``force`` for the targets ``goals``, with clearances and zones;
    ``scr`` is [`field_scratch`][]. From ``ip[PARALLEL]`` UAVs on, in as many chunks of
    UAVs as ``scr`` has, over the threads (each UAV's row is computed alone, so the threads
    change nothing)."""
    n, d = X.shape
    Y, bufs, works, cells, potential = scr
    for i in range(n):
        for a in range(d):
            Y[i, a] = X[i, a] + offsets[i, a]
    if n >= ip[PARALLEL]:
        _field_chunks(X, Y, goals, lap, keep, cut, obs, scr, fp, ip, h, tau, clearance_out,
                      in_zone, att, rep, force)  # fmt: skip
    else:
        _field_rows(0, n, X, Y, goals, lap, keep, cut, obs, bufs[0], works[0], cells[0],
                    potential, fp, ip, h, tau, clearance_out, in_zone, att, rep, force)  # fmt: skip


def _parallel(fn: Callable) -> Callable:
    return fn if numba is None else numba.njit(cache=True, parallel=True, _nrt=True)(fn)


_prange = range if numba is None else numba.prange


@_parallel
def _field_chunks(X, Y, goals, lap, keep, cut, obs, scr, fp, ip, h, tau, clearance_out,
                  in_zone, att, rep, force):  # fmt: skip
    """`_field_rows` over the chunks of ``scr``, in parallel."""
    n = X.shape[0]
    _, bufs, works, cells, potential = scr
    chunks = bufs.shape[0]
    for ch in _prange(chunks):
        _field_rows(ch * n // chunks, (ch + 1) * n // chunks, X, Y, goals, lap, keep, cut, obs,
                    bufs[ch], works[ch], cells[ch], potential, fp, ip, h, tau, clearance_out,
                    in_zone, att, rep, force)  # fmt: skip


@lean
def own_field(P, i, goal, h_i, tau_i, obs, fp, ip, cell, buf, work, att, rep):
    """The field a UAV with target ``goal`` would feel alone at ``P[i]`` (no consensus), as
    [`FieldPlanner.own_field`][swarmfield.method.planners.FieldPlanner.own_field]: attraction into
    ``att``, repulsion into ``rep``; returns whether the point is in an influence zone."""
    best, _ = repulsion_at(P, i, goal, obs, fp, ip[PLANNER], cell, buf, work, rep)
    zone = best < fp[RHO0]
    k, _ = gain(zone, norm(work[REL]), h_i, tau_i, fp, ip)
    for a in range(P.shape[1]):
        att[a] = -k * (P[i, a] - goal[a])
    return zone


@lean
def potential(Z, i, goal, h_i, tau_i, offsets, lap, obs, fp, ip, total, cell, buf, work, rep):
    """UAV ``i``'s potential at the configuration ``Z`` with target ``goal`` (as
    [`FieldPlanner.potential`][swarmfield.method.planners.FieldPlanner.potential]): the repulsive
    part only, or with ``total`` the whole (eq. 5 for ``apf``; eq. 11's terms in ``X_i`` for
    ``aapf``, over the full graph)."""
    best, u_rep = repulsion_at(Z, i, goal, obs, fp, ip[PLANNER], cell, buf, work, rep)
    if not total:
        return u_rep
    d = Z.shape[1]
    rel2 = 0.0
    for a in range(d):
        rel2 += (Z[i, a] - goal[a]) * (Z[i, a] - goal[a])
    if ip[PLANNER] == 0:
        return 0.5 * fp[K_ATT0] * rel2 + u_rep
    k, c = gain(best < fp[RHO0], np.sqrt(rel2), h_i, tau_i, fp, ip)
    lap_ptr, lap_idx, _ = lap
    spread = 0.0
    for e in range(lap_ptr[i], lap_ptr[i + 1]):
        j = lap_idx[e]
        if j != i:
            s = 0.0
            for a in range(d):
                g = (Z[i, a] + offsets[i, a]) - (Z[j, a] + offsets[j, a])
                s += g * g
            spread += s
    return 0.5 * (k * rel2 + c * spread) + u_rep


@inline
def _shape_s(z, code):
    if code == 0:
        return np.sign(z)
    if code == 1:
        return min(max(10.0 * z, -1.0), 1.0)
    return z / (abs(z) + 0.1)


@inline
def _shape_phi(a, code):
    if code == 0:
        return a
    if code == 1:
        return 2.0 * np.sqrt(a)
    r = np.sqrt(a)
    return 2.0 * r + 2.0 * a * r


@inline
def control_row(f, gamma_i, ip, out):
    """Eq. 19 with a Table 1 controller for one UAV's force ``f``, into ``out``."""
    d = f.shape[0]
    s_code, phi_code = ip[S_CODE], ip[PHI_CODE]
    if ip[DIRECTION] == 0:
        for a in range(d):
            z = f[a]
            out[a] = gamma_i * _shape_s(z, s_code) * _shape_phi(abs(z), phi_code)
        return
    size = norm(f)
    scale = 0.0
    if size > 0:
        scale = _shape_s(size, s_code) * _shape_phi(size, phi_code) / size
    for a in range(d):
        out[a] = gamma_i * scale * f[a]


@inline
def cruise_row(f, rho, v_max_i, a_max_i, limit_a, fp, out):
    """The ``cruise`` controller for one UAV's force ``f`` at distance ``rho`` from its
    target, into ``out`` (as [`Controller.cruise`][swarmfield.method.control.Controller.cruise])."""
    speed = min(v_max_i, rho / fp[APPROACH])
    if limit_a:
        speed = min(speed, np.sqrt(2.0 * fp[BRAKE] * a_max_i * rho))
    size = norm(f)
    scale = speed / size if size > 0 else 0.0
    for a in range(f.shape[0]):
        out[a] = scale * f[a]


@inline
def control(X, goals, force, gamma, v_max, a_max, fp, ip, u, change, offsets_k, offsets):
    """Eq. 19 with a Table 1 controller, or the ``cruise`` controller with the followers in
    their formation slots (``offsets_k`` the formation's ``offsets``) carried by the leader
    ([`Controller.carried`][swarmfield.method.control.Controller.carried]), into ``u``;
    ``change`` is scratch for one vector."""
    n, d = X.shape
    for i in range(n):
        if ip[DIRECTION] == 2:
            for a in range(d):
                change[a] = X[i, a] - goals[i, a]
            cruise_row(force[i], norm(change), v_max[i], a_max[i], ip[LIMIT_A], fp, u[i])
        else:
            control_row(force[i], gamma[i], ip, u[i])
    if ip[DIRECTION] != 2:
        return
    for i in range(1, n):
        rigid = True
        for a in range(d):
            rigid = rigid and offsets_k[i, a] == offsets[i, a]
        if not rigid:
            continue
        uw, ww, uu = 0.0, 0.0, 0.0
        for a in range(d):
            uw += u[i, a] * u[0, a]
            ww += u[0, a] * u[0, a]
            uu += u[i, a] * u[i, a]
        if ww <= 0.0:
            continue
        room = max(v_max[i] * v_max[i] - uu, 0.0)
        lam = (np.sqrt(uw * uw + ww * room) - uw) / ww
        if ip[LIMIT_A]:
            reach = v_max[i] * v_max[i] / (2 * fp[BRAKE] * a_max[i])
        else:
            reach = v_max[i] * fp[APPROACH]
        for a in range(d):
            change[a] = X[i, a] - goals[i, a]
        lam = min(min(lam, 1.0), max(1.0 - norm(change) / reach, 0.0))
        for a in range(d):
            u[i, a] = u[i, a] + lam * u[0, a]


@inline
def limit(v, cap):
    """Shorten ``v`` in place to at most ``cap`` in norm (as
    [`vehicle.limit_norm`][swarmfield.model.vehicle.limit_norm])."""
    size = norm(v)
    if size > cap:
        scale = min(1.0, cap / size)
        for a in range(v.shape[0]):
            v[a] = v[a] * scale


@inline
def fly(u, V, i, v_max, a_max, dt, limit_v, limit_a, change):
    """UAV ``i``'s command ``u[i]`` made the velocity its vehicle flies, in place
    ([`Vehicle.velocity`][swarmfield.model.vehicle.Vehicle.velocity]): capped at ``v_max[i]``,
    then at most ``a_max[i] dt`` from the present velocity ``V[i]`` (which the caller
    updates); ``change`` is scratch for one vector."""
    if limit_v:
        limit(u[i], v_max[i])
    if limit_a:
        for a in range(u.shape[1]):
            change[a] = u[i, a] - V[i, a]
        limit(change, a_max[i] * dt)
        for a in range(u.shape[1]):
            u[i, a] = V[i, a] + change[a]


@jit
def near_pairs(X, reach):
    """Index pairs ``(i, j)``, ``i < j``, of the UAVs at ``X`` whose centres are at most
    ``reach`` apart, in lexicographic order as two arrays: a sweep over the UAVs sorted by x,
    measuring only the pairs closer than ``reach`` in x."""
    n, d = X.shape
    order = np.argsort(X[:, 0])
    keys = np.empty(4 * n, dtype=np.int64)
    count = 0
    for p in range(n):
        i0 = order[p]
        for q in range(p + 1, n):
            j0 = order[q]
            if X[j0, 0] - X[i0, 0] > reach:
                break
            dist2 = 0.0
            for a in range(d):
                dist2 += (X[j0, a] - X[i0, a]) ** 2
            if dist2 > reach * reach:
                continue
            if count == keys.shape[0]:
                keys = np.concatenate((keys, np.empty_like(keys)))
            keys[count] = min(i0, j0) * n + max(i0, j0)
            count += 1
    keys = np.sort(keys[:count])
    return keys // n, keys % n


@jit
def separation(X, radii, radius, gain, out):
    """The separation forces ([`swarmfield.method.fields.separation.separation`][]) on the UAVs at
    ``X`` into ``out``, over [`near_pairs`][] within ``radius`` plus twice the largest body
    radius (those farther have a gap of at least ``radius``), summed in their lexicographic
    order as numpy's ``bincount`` sums them."""
    n, d = X.shape
    out[:] = 0.0
    if n < 2:
        return
    first, second = near_pairs(X, radius + 2.0 * radii.max())
    plus = np.zeros((n, d))
    v = np.empty(d)
    push = np.empty(d)
    for c in range(first.shape[0]):
        i, j = first[c], second[c]
        for a in range(d):
            v[a] = X[i, a] - X[j, a]
        dist = norm(v)
        s = max(dist - radii[i] - radii[j], RHO_FLOOR)
        if not s < radius:
            continue
        coef = gain * (1.0 / s - 1.0 / radius) / (s * s)
        if dist > COINCIDENT:
            for a in range(d):
                push[a] = coef * (v[a] / dist)
        else:  # no direction between them: the golden-angle one of their indices
            angle = 2.0 * np.pi * ((i * n + j) * GOLDEN % 1.0)
            push[:] = 0.0
            push[0] = coef * np.cos(angle)
            push[1] = coef * np.sin(angle)
        for a in range(d):
            plus[i, a] += push[a]
            out[j, a] += push[a]
    for i in range(n):
        for a in range(d):
            out[i, a] = plus[i, a] - out[i, a]
