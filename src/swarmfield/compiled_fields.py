"""Fields, potentials and controllers for the compiled engine, numba-compiled.

The same formulas as :mod:`swarmfield.fields` (the specification) in the same order: the
classical repulsion (eq. 9) or the goal-scaled one (eqs. 14-16) and their potentials (eqs. 6
and 12), the goal and consensus attraction (eq. 13, sign corrected) with its potential
(eq. 11), the adaptive gain (eq. 18) and the Table 1 controllers (eq. 19). Integer and real
parameters travel in two arrays, ``ip`` and ``fp`` (positions named below).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from swarmfield.compiled_shapes import (
    BC,
    BH,
    CC,
    CR,
    GRID,
    PFIELD,
    PPTR,
    box_rho,
    candidates,
    circle_rho,
    clearance,
    convex_rho,
    edge_gap,
    inline,
    jit,
    norm,
    normal_of,
    numba,
    poly_rho,
)
from swarmfield.fields._pairs import RHO_FLOOR
from swarmfield.fields.aapf import GAIN_DELTA, RHO_G_FLOOR

#: Positions in ``fp``.
K_ATT0, K_REP, RHO0, B, RHO_G, DT, TOL, ALPHA, MAX_STEP, MIN_CLEAR = range(10)
#: Positions in ``ip``.
(PLANNER, GOAL_ONLY, S_CODE, PHI_CODE, DIRECTION, MAX_STEPS, RECORD_EVERY, STOP_ON_HIT,
 LIMIT_V, LIMIT_A, PARALLEL, CHUNKS) = range(12)  # fmt: skip


@inline
def _element(r_obs, normal, safe, rel, fp, planner, rep):
    """One repulsion element at signed distance ``r_obs`` with unit normal ``normal`` added
    into ``rep`` (eq. 9 for ``apf``, eqs. 14-16 for ``aapf``, as
    :func:`swarmfield.fields.apf.repulsion` and :func:`swarmfield.fields.aapf.repulsion`);
    returns its potential (eq. 6 or 12)."""
    k_rep, rho0, b = fp[K_REP], fp[RHO0], fp[B]
    r = max(r_obs, RHO_FLOOR)
    gap = 1.0 / r - 1.0 / rho0
    if planner == 0:
        for a in range(rep.shape[0]):
            rep[a] += (k_rep * gap / r**2) * normal[a]
        return 0.5 * k_rep * gap**2
    scale = safe**b
    away = k_rep * gap / r**2 * scale
    toward = -0.5 * b * k_rep * gap**2 * safe ** (b - 1.0)
    for a in range(rep.shape[0]):
        rep[a] += away * normal[a] + toward * (rel[a] / safe)
    return 0.5 * k_rep * gap**2 * scale


@inline
def scratch(d):
    """Scratch vectors for :func:`repulsion_at`: separate arrays in a tuple, not rows of one
    (a row is a view, and every view taken in a loop costs two reference count updates)."""
    return np.zeros(d), np.zeros(d), np.zeros(2)


@inline
def _elements(P, i, obs, j, r_obs, safe, rel, fp, planner, work, rep):
    """Obstacle ``j``'s repulsion at ``P[i]``, at signed distance ``r_obs < rho0``, added
    into ``rep``: one element, or each edge of a polygon within ``rho0`` with
    ``polygon_field: edges``; returns the potential."""
    rho0 = fp[RHO0]
    _, normal, gap = work
    convex = obs[CR].shape[0] + obs[BC].shape[0]
    if j < convex or obs[PFIELD][0] == 1:
        normal_of(P, i, obs, j, normal)
        return _element(r_obs, normal, safe, rel, fp, planner, rep)
    sign = -1.0 if r_obs < 0 else 1.0
    ptr = obs[PPTR]
    potential = 0.0
    for edge in range(ptr[j - convex], ptr[j - convex + 1]):
        d2 = edge_gap(P, i, obs, edge, gap)
        if d2 < rho0**2:
            dist = np.sqrt(d2)
            for a in range(2):
                normal[a] = sign * (gap[a] / dist) if dist > 0 else 0.0
            potential += _element(sign * dist, normal, safe, rel, fp, planner, rep)
    return potential


@inline
def repulsion_at(P, i, goal, obs, fp, planner, cell, buf, work, rep):
    """The repulsion at ``P[i]`` for a UAV with target ``goal`` into ``rep``, summed over the
    elements within ``rho0`` (obstacles, or a polygon's edges with ``polygon_field: edges``)
    in obstacle order; returns the point's clearance and the repulsive potential. ``work``
    is :func:`scratch`: ``work[0]`` holds ``P[i] - goal`` after the call. Circles and boxes
    come from the grid when it is in use, polygons are measured apart."""
    d = P.shape[1]
    rho0 = fp[RHO0]
    rel = work[0]
    for a in range(d):
        rel[a] = P[i, a] - goal[a]
        rep[a] = 0.0
    safe = max(norm(rel), RHO_G_FLOOR)
    potential = 0.0
    best = np.inf
    cc, cr, bc, bh = obs[CC], obs[CR], obs[BC], obs[BH]
    mc, mb = cr.shape[0], bc.shape[0]
    if obs[GRID][2] == 0.0:
        for j in range(mc):
            r_obs = circle_rho(P, i, cc, cr, j)
            best = min(best, r_obs)
            if r_obs < rho0:
                potential += _elements(P, i, obs, j, r_obs, safe, rel, fp, planner, work, rep)
        for j in range(mb):
            r_obs = box_rho(P, i, bc, bh, j)
            best = min(best, r_obs)
            if r_obs < rho0:
                potential += _elements(P, i, obs, mc + j, r_obs, safe, rel, fp, planner, work,
                                       rep)  # fmt: skip
    else:
        for e in range(candidates(P, i, obs, cell, buf)):
            j = buf[e]
            r_obs = convex_rho(P, i, j, cc, cr, bc, bh)
            best = min(best, r_obs)
            if r_obs < rho0:
                potential += _elements(P, i, obs, j, r_obs, safe, rel, fp, planner, work, rep)
    for p in range(obs[PPTR].shape[0] - 1):
        r_obs = poly_rho(P, i, obs, p)
        best = min(best, r_obs)
        if r_obs < rho0:
            potential += _elements(P, i, obs, mc + mb + p, r_obs, safe, rel, fp, planner, work,
                                   rep)  # fmt: skip
    if best >= rho0 and obs[GRID][2] != 0.0:  # none within rho0: the nearest is farther
        best = clearance(P, i, obs, cell, buf)
    return best, potential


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
    :meth:`Formation.laplacian_without`)."""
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


@jit
def _field_rows(lo, hi, X, Y, goals, lap, keep, cut, obs, buf, fp, ip, h, tau,
                clearance_out, in_zone, att, rep_out, force):  # fmt: skip
    """:func:`field` for the UAVs ``lo..hi-1``, with scratch arrays of their own."""
    d = X.shape[1]
    lap_ptr, lap_idx, lap_val = lap
    planner = ip[PLANNER]
    rep = np.zeros(d)
    work = scratch(d)
    cell = np.zeros(3, dtype=np.int64)
    for i in range(lo, hi):
        best, _ = repulsion_at(X, i, goals[i], obs, fp, planner, cell, buf, work, rep)
        clearance_out[i] = best
        in_zone[i] = best < fp[RHO0]
        rel = work[0]
        k, c = gain(in_zone[i], norm(rel), h[i], tau[i], fp, ip)
        for a in range(d):
            pull = 0.0
            if planner == 1:
                pull = consensus(Y, i, a, lap_ptr, lap_idx, lap_val, keep, cut)
            att[i, a] = -k * rel[a] - c * pull
            rep_out[i, a] = rep[a]
            force[i, a] = att[i, a] + rep[a]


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


@jit
def field(X, offsets, lap, keep, cut, obs, bufs, fp, ip, h, tau, goals, clearance_out,
          in_zone, att, rep, force):  # fmt: skip
    """The attraction, the repulsion and their sum, the resultant (eq. 10), at ``X`` into
    ``att``, ``rep`` and ``force`` for the targets ``goals``, with clearances and zones;
    from ``ip[PARALLEL]`` UAVs on, in ``bufs.shape[0]`` chunks of UAVs over the threads
    (each UAV's row is computed alone, so the threads change nothing)."""
    n = X.shape[0]
    Y = X + offsets
    if n >= ip[PARALLEL]:
        _field_chunks(X, Y, goals, lap, keep, cut, obs, bufs, fp, ip, h, tau, clearance_out,
                      in_zone, att, rep, force)  # fmt: skip
    else:
        _field_rows(0, n, X, Y, goals, lap, keep, cut, obs, bufs[0], fp, ip, h, tau,
                    clearance_out, in_zone, att, rep, force)  # fmt: skip


def _parallel(fn: Callable) -> Callable:
    return fn if numba is None else numba.njit(cache=True, parallel=True)(fn)


_prange = range if numba is None else numba.prange


@_parallel
def _field_chunks(X, Y, goals, lap, keep, cut, obs, bufs, fp, ip, h, tau, clearance_out,
                  in_zone, att, rep, force):  # fmt: skip
    """:func:`_field_rows` over ``bufs.shape[0]`` chunks of UAVs, in parallel."""
    n = X.shape[0]
    chunks = bufs.shape[0]
    for ch in _prange(chunks):
        _field_rows(ch * n // chunks, (ch + 1) * n // chunks, X, Y, goals, lap, keep, cut, obs,
                    bufs[ch], fp, ip, h, tau, clearance_out, in_zone, att, rep, force)  # fmt: skip


@jit
def own_field(P, i, goal, h_i, tau_i, obs, fp, ip, cell, buf, work, att, rep):
    """The field a UAV with target ``goal`` would feel alone at ``P[i]`` (no consensus), as
    :meth:`FieldPlanner.own_field`: attraction into ``att``, repulsion into ``rep``; returns
    whether the point is in an influence zone."""
    best, _ = repulsion_at(P, i, goal, obs, fp, ip[PLANNER], cell, buf, work, rep)
    zone = best < fp[RHO0]
    k, _ = gain(zone, norm(work[0]), h_i, tau_i, fp, ip)
    for a in range(P.shape[1]):
        att[a] = -k * (P[i, a] - goal[a])
    return zone


@jit
def potential(Z, i, goal, h_i, tau_i, offsets, lap, obs, fp, ip, total, cell, buf, work, rep):
    """UAV ``i``'s potential at the configuration ``Z`` with target ``goal`` (as
    :meth:`FieldPlanner.potential`): the repulsive part only, or with ``total`` the whole
    (eq. 5 for ``apf``; eq. 11's terms in ``X_i`` for ``aapf``, over the full graph)."""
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
def limit(v, cap):
    """Shorten ``v`` in place to at most ``cap`` in norm (as :func:`vehicle.limit_norm`)."""
    size = norm(v)
    if size > cap:
        scale = min(1.0, cap / size)
        for a in range(v.shape[0]):
            v[a] = v[a] * scale
