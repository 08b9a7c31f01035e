"""The escape of [`swarmfield.method.escape`][] (paper section 3.3) for the compiled engine.

One function per method of [`swarmfield.method.escape.Escape`][], computing the same values in the
same order: the stall detector, the leader's trail, detection (stall and look-ahead), the
start of an escape (rotation basis, eq. 22, and the traced shortest arc), the annealing
iteration (eqs. 20-21) and the escape flight (eq. 23). Random numbers come from numpy's
PCG64 generator, stepped here as numpy steps it ([`uniform`][]), so a compiled run draws the
very numbers the numpy run draws from the scenario's seed.

State and settings travel as tuples of arrays ([`state`][], [`settings`][]); the escape
events are rows of two arrays turned into the numpy run's event dicts by [`events`][].
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from swarmfield.engine.compiled.fields import (
    DIRECTION,
    LIMIT_A,
    SEPARATION,
    control_row,
    cruise_row,
    own_field,
    potential,
    scratch,
)
from swarmfield.engine.compiled.shapes import (
    distance,
    inline,
    jit,
    lean,
    nearest,
    norm,
    normal_of,
    segment_clear,
)
from swarmfield.method.escape import FALLBACK_ROTATION_DEG, MAX_TRAIL, _sense_name

if TYPE_CHECKING:
    from swarmfield.model.scenario import Scenario

#: Positions in the state tuple (few arrays: a function's arguments, and so its compile time,
#: grow with every array in the tuple): per-UAV integers and flags ``(n, 8)``, per-UAV reals
#: ``(n, 6)``, per-UAV vectors ``(8, n, d)``, the stall detector's window, the trail, counts,
#: the random state and the events.
FLAGS, REALS, VECTORS, HISTORY, TRAIL, COUNTS, RNG, EV_INT, EV_REAL = range(9)
#: Columns of ``FLAGS``, of ``REALS`` and rows of ``VECTORS``.
ACTIVE, FOLLOWING, RESTART, ATTEMPTS, ITERATIONS, ACCEPTED, EVENT, FILLED = range(8)
PHI, PHI_CAP, THETA_MAX, MAGNITUDE, TEMPERATURE, FLOWN = range(6)
TRAP, A, BASIS_B, HEADING, LAST, TRAIL_POINT, OLDER, NEWER = range(8)
#: Positions in ``COUNTS``: positions pushed into the stall detector, trail points kept, the
#: oldest trail point's row, events recorded.
PUSHED, TRAIL_LEN, TRAIL_HEAD, N_EVENTS = range(4)
#: Columns of ``EV_INT`` and ``EV_REAL``.
EV_UAV, EV_START, EV_END, EV_OUTCOME, EV_ITERATIONS, EV_ACCEPTED = range(6)
EV_PHI, EV_PATH, EV_SENSE, EV_TRAP = range(4)
OUTCOMES = ("unfinished", "escaped", "failed", "caught")
#: Positions in the real settings.
(STALL_DISTANCE, GOAL_MARGIN, T0, BETA, T_MIN, STEP, MAX_LENGTH, PATH_CLEARANCE, MIN_DISTANCE,
 C, THETA0, MAX_ROTATION) = range(12)  # fmt: skip
#: Positions in the integer settings.
(ON, DEFLECTED, LOOKAHEAD, MAX_ITERATIONS, MAX_ATTEMPTS, PER_EULER_STEP, STOP_TURNING, RULE,
 TOTAL_ENERGY, SLIDE, WITH_REPULSION, ANGLE_TEST, SUSPEND, TRAIL_FOLLOW, EVERY,
 LOOKAHEAD_STEPS, TRACE_STEPS) = range(17)  # fmt: skip
RULES = {"cross": 0, "trace": 1, "angles": 2}
SUSPEND_CODES = {"escaping": 0, "blocked": 1, "never": 2}

# numpy's PCG64 (XSL-RR 128/64): the state advances by a 128-bit LCG, the output folds it.
_MULT_HI = np.uint64(2549297995355413924)
_MULT_LO = np.uint64(4865540595714422341)
_MASK32 = np.uint64(0xFFFFFFFF)
_U32, _U11, _U58, _U63, _U64 = (np.uint64(k) for k in (32, 11, 58, 63, 64))
_ONE, _ZERO = np.uint64(1), np.uint64(0)


@jit
def _mul_wide(a, b):
    """The 128-bit product of two 64-bit words, as (high, low) words."""
    a_lo, a_hi = a & _MASK32, a >> _U32
    b_lo, b_hi = b & _MASK32, b >> _U32
    p0, p1, p2, p3 = a_lo * b_lo, a_lo * b_hi, a_hi * b_lo, a_hi * b_hi
    mid = (p0 >> _U32) + (p1 & _MASK32) + (p2 & _MASK32)
    return p3 + (p1 >> _U32) + (p2 >> _U32) + (mid >> _U32), (p0 & _MASK32) | (mid << _U32)


@jit
def uniform(rng):
    """The next double in ``[0, 1)`` of numpy's ``Generator(PCG64).random()`` whose state
    ``rng`` holds (state high, low, increment high, low words), advancing it."""
    hi, lo = _mul_wide(rng[1], _MULT_LO)
    hi = hi + rng[1] * _MULT_HI + rng[0] * _MULT_LO
    new_lo = lo + rng[3]
    hi = hi + rng[2] + (_ONE if new_lo < lo else _ZERO)
    rng[0], rng[1] = hi, new_lo
    x = hi ^ new_lo
    turn = hi >> _U58
    out = (x >> turn) | (x << ((_U64 - turn) & _U63))
    return np.float64(out >> _U11) * (1.0 / 9007199254740992.0)


def rng_words(rng: np.random.Generator) -> np.ndarray:
    """The state of a PCG64 generator as [`uniform`][] reads it."""
    state = rng.bit_generator.state
    if state["bit_generator"] != "PCG64":
        raise ValueError(f"the compiled escape steps PCG64, not {state['bit_generator']}")
    s, inc = state["state"]["state"], state["state"]["inc"]
    mask = (1 << 64) - 1
    return np.array([s >> 64, s & mask, inc >> 64, inc & mask], dtype=np.uint64)


#: Rows of the escape's vector scratch (``probe[2]``, [`probe`][]): a point of a traced
#: segment, the end of a step ahead, a follower's slot, a UAV less its trap point, a surface
#: normal and the outward unit vector, a steered heading, an escaping UAV's force, and the
#: attraction and repulsion at the end of the leader's look-ahead, the look-ahead's force, its
#: point and its last `LOOK_PAST` points (rows ``PAST ... PAST + LOOK_PAST - 1``).
LOOK_PAST = 5
VECTOR_ROWS = 12 + LOOK_PAST
(HERE, AHEAD, SLOT, REL_TRAP, NORMAL, OUTWARD, STEERED, FORCE, LOOK_ATT, LOOK_REP, LOOK_FORCE,
 POINT, PAST) = range(13)  # fmt: skip
#: Rows of ``probe[3]``: whether each UAV stalled this step, the UAVs due an iteration.
MARK_ROWS = 2
STALLED, DUE = range(MARK_ROWS)


@jit
def probe(cell, buf, n, d):
    """Scratch for the escape of ``n`` UAVs in ``d`` dimensions, so the functions called
    every step allocate nothing: the grid cell ``cell`` and obstacle buffer ``buf`` of the
    obstacle queries, vectors (rows `HERE` ...), per-UAV marks (rows `STALLED`,
    `DUE`) and the fields' [`scratch`][swarmfield.engine.compiled.fields.scratch]."""
    vectors, marks = np.zeros((VECTOR_ROWS, d)), np.zeros((MARK_ROWS, n), dtype=np.int64)
    return cell, buf, vectors, marks, scratch(d)


@lean
def _angle(u, v):
    """Angle in ``[0, pi]`` between ``u`` and ``v``, 0 where either is zero (as
    [`swarmfield.method.escape.angle_between`][])."""
    nu, nv = norm(u), norm(v)
    if not (nu > 0 and nv > 0):
        return 0.0
    dot = 0.0
    for a in range(u.shape[0]):
        dot += u[a] * v[a]
    return np.arccos(min(max(dot / (nu * nv), -1.0), 1.0))


@inline
def _push(es, X, stalled, limit):
    """[`StallDetector.push`][swarmfield.method.escape.StallDetector.push] of ``X``; ``stalled``
    gets whether each UAV's net movement over the full window is below ``limit``."""
    history, counts = es[HISTORY], es[COUNTS]
    older, newer, filled = es[VECTORS][OLDER], es[VECTORS][NEWER], es[FLAGS][:, FILLED]
    size = history.shape[0]
    half = size // 2
    n, d = X.shape
    slot = counts[PUSHED] % size
    middle = (counts[PUSHED] + half) % size
    for i in range(n):
        for a in range(d):
            older[i, a] += history[middle, i, a] - history[slot, i, a]
            newer[i, a] += X[i, a] - history[middle, i, a]
            history[slot, i, a] = X[i, a]
        filled[i] += 1
    counts[PUSHED] += 1
    if counts[PUSHED] % size == 0:  # exactly, once a window; the oldest row is row 0 now
        for i in range(n):
            for a in range(d):
                older[i, a] = 0.0
                newer[i, a] = 0.0
                for r in range(half):
                    older[i, a] += history[r, i, a]
                for r in range(half, size):
                    newer[i, a] += history[r, i, a]
    for i in range(n):
        stalled[i] = filled[i] >= size and 2.0 * distance(newer[i], older[i]) / half < limit


@lean
def _forget(es, i):
    """[`StallDetector.forget`][swarmfield.method.escape.StallDetector.forget] for UAV ``i``."""
    es[HISTORY][:, i] = 0.0
    es[VECTORS][OLDER, i] = 0.0
    es[VECTORS][NEWER, i] = 0.0
    es[FLAGS][i, FILLED] = 0


@lean
def _clear(p, q, efp, obs, tmp):
    return segment_clear(p, q, efp[PATH_CLEARANCE], obs, tmp[0], tmp[1], tmp[2][HERE : HERE + 1])


@lean
def _trail_row(es, back):
    """The row of the trail point ``back`` places before the newest."""
    counts = es[COUNTS]
    return (counts[TRAIL_HEAD] + counts[TRAIL_LEN] - 1 - back) % es[TRAIL].shape[0]


@inline
def _track(es, X, offsets, efp, eip, obs, tmp):
    """`Escape._track`: extend the leader's trail; every window, point each follower
    whose way to its slot is blocked at the newest trail point it can see."""
    n, d = X.shape
    counts, trail = es[COUNTS], es[TRAIL]
    if distance(X[0], trail[_trail_row(es, 0)]) >= efp[STEP]:
        row = counts[TRAIL_HEAD]
        if counts[TRAIL_LEN] < trail.shape[0]:
            row = (counts[TRAIL_HEAD] + counts[TRAIL_LEN]) % trail.shape[0]
            counts[TRAIL_LEN] += 1
        else:
            counts[TRAIL_HEAD] = (counts[TRAIL_HEAD] + 1) % trail.shape[0]
        for a in range(d):
            trail[row, a] = X[0, a]
    if counts[PUSHED] % eip[EVERY]:
        return
    following, point = es[FLAGS][:, FOLLOWING], es[VECTORS][TRAIL_POINT]
    slot = tmp[2][SLOT]
    following[:] = 0
    for i in range(1, n):
        for a in range(d):
            slot[a] = X[0, a] - offsets[i, a]
        if _clear(X[i], slot, efp, obs, tmp):
            continue
        for back in range(counts[TRAIL_LEN]):
            seen = trail[_trail_row(es, back)]
            if _clear(X[i], seen, efp, obs, tmp):
                following[i] = 1
                for a in range(d):
                    point[i, a] = seen[a]
                break


@lean
def _escaped(x, trap, a_vec, goal, efp, eip, obs, tmp):
    """`Escape._escaped` for one UAV."""
    if not distance(x, trap) >= efp[MIN_DISTANCE]:
        return False
    if eip[ANGLE_TEST]:
        if not eip[DEFLECTED]:
            return True
        r = tmp[2][REL_TRAP]
        for a in range(x.shape[0]):
            r[a] = x[a] - trap[a]
        return _angle(r, a_vec) >= efp[THETA0]
    return _clear(x, goal, efp, obs, tmp)


@lean
def _slide(x, heading, obs, tmp, out):
    """`Escape._slide`: the heading with its part into the nearest surface removed,
    into ``out`` (not ``heading`` itself)."""
    d = x.shape[0]
    here = x.reshape(1, d)
    rho_x, which = nearest(here, 0, obs)
    normal, outward = tmp[2][NORMAL], tmp[2][OUTWARD]
    normal[:] = 0.0
    normal_of(here, 0, obs, which, normal)
    inward = 0.0
    for a in range(d):
        foot = x[a] - rho_x * normal[a]
        outward[a] = (x[a] - foot) / max(rho_x, 1e-12)
        inward += heading[a] * outward[a]
    inward = min(inward, 0.0)
    for a in range(d):
        out[a] = heading[a] - inward * outward[a]
    size = norm(out)
    for a in range(d):
        out[a] = out[a] / size if size > 0 else 0.0


@lean
def _steer(x, heading, efp, eip, obs, tmp, out):
    """`Escape._steer`: the heading (slid along a wall it is blocked by) into ``out``
    (not ``heading`` itself); returns whether the step ahead along it is clear."""
    d = x.shape[0]
    ahead = tmp[2][AHEAD]
    for a in range(d):
        out[a] = heading[a]
        ahead[a] = x[a] + efp[STEP] * heading[a]
    clear = _clear(x, ahead, efp, obs, tmp)
    if eip[SLIDE] and not clear:
        _slide(x, heading, obs, tmp, out)
        for a in range(d):
            ahead[a] = x[a] + efp[STEP] * out[a]
        clear = _clear(x, ahead, efp, obs, tmp)
    return clear


@jit
def _trace(x, a_vec, b_vec, theta, phi_cap, goal, phi0, efp, eip, obs, tmp):
    """`Escape._trace` for one arc: its path length, ``inf`` where it gets stuck."""
    pos = x.copy()
    heading = tmp[2][STEERED]
    phi = phi0
    for k in range(1, eip[TRACE_STEPS] + 1):
        phi = min(phi + theta, phi_cap)
        if not _steer(pos, np.cos(phi) * a_vec + np.sin(phi) * b_vec, efp, eip, obs, tmp,
                      heading):  # fmt: skip
            return np.inf
        pos = pos + efp[STEP] * heading
        if _escaped(pos, x, a_vec, goal, efp, eip, obs, tmp):
            return k * efp[STEP]
    return np.inf


@jit
def _basis(f_att, f_rep, rule):
    """[`swarmfield.method.escape.rotation_basis`][] for one UAV: ``a``, ``b`` and the sense."""
    d = f_rep.shape[0]
    a_vec = f_rep / norm(f_rep)
    if d == 2:
        diff = f_att - f_rep
        if rule == 2:
            theta_a = np.arctan2(f_att[1], f_att[0])
            theta_b = np.arctan2(diff[1], diff[0])
            sense = -1.0 if theta_a > theta_b else 1.0
        else:
            sense = -1.0 if f_att[0] * diff[1] - f_att[1] * diff[0] < 0 else 1.0
        b_vec = np.empty(2)
        b_vec[0] = sense * -a_vec[1]
        b_vec[1] = sense * a_vec[0]
        return a_vec, b_vec, sense
    dot = 0.0
    for k in range(d):
        dot += f_att[k] * a_vec[k]
    along = f_att - dot * a_vec
    size = norm(along)
    if size < 1e-12 * (1.0 + norm(f_att)):  # F_att parallel to F_rep
        helper = np.zeros(3)
        helper[0 if abs(a_vec[0]) < 0.9 else 1] = 1.0
        along = np.cross(a_vec, helper)
        size = norm(along)
    return a_vec, along / size, 0.0


@jit
def _random_direction(rng, d):
    """A uniformly random unit vector (as `Escape._random_directions`)."""
    out = np.empty(d)
    if d == 2:
        angle = 2.0 * np.pi * uniform(rng)
        out[0], out[1] = np.cos(angle), np.sin(angle)
        return out
    z = 2.0 * uniform(rng) - 1.0
    angle = 2.0 * np.pi * uniform(rng)
    r = np.sqrt(1.0 - z * z)
    out[0], out[1], out[2] = r * np.cos(angle), r * np.sin(angle), z
    return out


@jit
def _start(es, k, X, i, f_att, f_rep, goal, magnitude, efp, eip, starts, obs, tmp):
    """`Escape._start` for UAV ``i`` at step ``k``: the escape's state and its event;
    ``F_e`` has the magnitude ``||f_rep||`` unless ``magnitude`` is not negative."""
    es[FLAGS][i, ACTIVE] = 1
    es[FLAGS][i, ATTEMPTS] += 1
    es[VECTORS][TRAP, i] = X[i]
    es[REALS][i, TEMPERATURE] = efp[T0]
    es[FLAGS][i, ITERATIONS] = 0
    es[FLAGS][i, ACCEPTED] = 0
    es[REALS][i, FLOWN] = 0.0
    _forget(es, i)
    es[REALS][i, MAGNITUDE] = norm(f_rep) if magnitude < 0 else magnitude
    sense = 0.0
    if eip[DEFLECTED]:
        a_vec, b_vec, sense = _basis(f_att, f_rep, eip[RULE])
        theta_c = _angle(f_rep, f_att)
        room = theta_c - np.pi / efp[C]
        cap = efp[MAX_ROTATION]
        fallback = math.radians(FALLBACK_ROTATION_DEG) if cap == np.inf else cap
        theta_max = min(room, cap) if room > 0 else fallback
        phi_cap = theta_c if eip[STOP_TURNING] else np.inf
        phi = 0.0
        if eip[RULE] == 1:  # trace both senses from every start turn; fly the shortest
            best, pick = np.inf, 0
            for r in range(2 * starts.shape[0]):
                turn = min(starts[r // 2], phi_cap)
                way = b_vec if r % 2 == 0 else -b_vec
                length = _trace(X[i], a_vec, way, theta_max / 2, phi_cap, goal, turn, efp, eip,
                                obs, tmp)  # fmt: skip
                if length < best:
                    best, pick = length, r
            phi = min(starts[pick // 2], phi_cap)
            if pick % 2 == 1:
                sense, b_vec = -sense, -b_vec
        es[VECTORS][A, i], es[VECTORS][BASIS_B, i] = a_vec, b_vec
        es[REALS][i, THETA_MAX], es[REALS][i, PHI_CAP], es[REALS][i, PHI] = theta_max, phi_cap, phi
        es[VECTORS][HEADING, i] = np.cos(phi) * a_vec + np.sin(phi) * b_vec
    else:
        es[VECTORS][HEADING, i] = _random_direction(es[RNG], X.shape[1])
    counts = es[COUNTS]
    row = counts[N_EVENTS]
    counts[N_EVENTS] += 1
    es[FLAGS][i, EVENT] = row
    ev, real = es[EV_INT], es[EV_REAL]
    ev[row, EV_UAV], ev[row, EV_START], ev[row, EV_END] = i, k, -1
    ev[row, EV_OUTCOME], ev[row, EV_ITERATIONS], ev[row, EV_ACCEPTED] = 0, 0, 0
    real[row, EV_PHI], real[row, EV_PATH], real[row, EV_SENSE] = es[REALS][i, PHI], 0.0, sense
    real[row, EV_TRAP:] = X[i]


@lean
def _finish(es, k, i, outcome):
    """`Escape._finish` for UAV ``i`` at step ``k``."""
    row = es[FLAGS][i, EVENT]
    ev = es[EV_INT]
    ev[row, EV_END], ev[row, EV_OUTCOME] = k, outcome
    ev[row, EV_ITERATIONS], ev[row, EV_ACCEPTED] = es[FLAGS][i, ITERATIONS], es[FLAGS][i, ACCEPTED]
    es[EV_REAL][row, EV_PATH] = es[REALS][i, FLOWN]
    es[FLAGS][i, ACTIVE] = 0
    _forget(es, i)
    es[FLAGS][i, RESTART] = 1


@lean
def _look_ahead(X, goal, field_args, efp, eip, tmp, att, rep):
    """`Escape._look_ahead` for the leader: whether its own field, followed ahead,
    stalls where the escape rule applies; the forces where the path ended into ``att`` and
    ``rep``. The path's point and its last `LOOK_PAST` points are rows of ``tmp[2]``."""
    _, _, obs, fp, ip, h, tau = field_args
    cell, buf, vec, _, work = tmp
    d = X.shape[1]
    P, force = vec[POINT : POINT + 1], vec[LOOK_FORCE]
    for a in range(d):
        P[0, a] = X[0, a]
        vec[PAST, a] = X[0, a]
        att[a] = 0.0
        rep[a] = 0.0
    trapped = False
    for moves in range(1, eip[LOOKAHEAD_STEPS] + 1):
        zone = own_field(P, 0, goal, h[0], tau[0], obs, fp, ip, cell, buf, work, att, rep)
        away = distance(P[0], goal) > efp[GOAL_MARGIN]
        for a in range(d):
            force[a] = att[a] + rep[a]
        size = norm(force)
        row = PAST + moves % LOOK_PAST
        for a in range(d):
            P[0, a] += efp[STEP] * (force[a] / size if size > 0 else 0.0)
            vec[row, a] = P[0, a]
        stalled = moves >= 4 and distance(P[0], vec[PAST + (moves - 4) % LOOK_PAST]) < efp[STEP]
        hit = stalled and zone and away
        if eip[DEFLECTED]:
            hit = hit and _angle(rep, att) > np.pi / efp[C]
        trapped = trapped or hit
        if stalled or not zone or not away:
            break
    return trapped


@jit
def _goal_of(Z, i, goal, offsets, es):
    """UAV ``i``'s target at configuration ``Z``
    ([`FieldPlanner.targets`][swarmfield.method.planners.FieldPlanner.targets])."""
    if es[FLAGS][i, FOLLOWING]:
        return es[VECTORS][TRAIL_POINT, i].copy()
    return goal.copy() if i == 0 else Z[0] - offsets[i]


@jit
def _iterate(es, X, due, count, goal, field_args, efp, eip, tmp):
    """`Escape._iterate` for the UAVs ``due[:count]``: candidate headings, the energy
    change of the step ``step`` ahead along each (all of them moved at once), the Metropolis
    rule (eq. 20) and the cooling (eq. 21)."""
    offsets, lap, obs, fp, ip, h, tau = field_args
    cell, buf, vec, _, work = tmp
    d = X.shape[1]
    rng = es[RNG]
    theta = np.zeros(count)
    heading = np.empty((count, d))
    clear = np.empty(count, dtype=np.bool_)
    for c in range(count):
        i = due[c]
        if eip[DEFLECTED]:
            t = es[REALS][i, THETA_MAX] * (1.0 - uniform(rng))
            theta[c] = min(t, max(es[REALS][i, PHI_CAP] - es[REALS][i, PHI], 0.0))
            phi = es[REALS][i, PHI] + theta[c]
            heading[c] = np.cos(phi) * es[VECTORS][A, i] + np.sin(phi) * es[VECTORS][BASIS_B, i]
        else:
            heading[c] = _random_direction(rng, d)
    trial = X.copy()
    steered = vec[STEERED]
    for c in range(count):
        i = due[c]
        clear[c] = _steer(X[i], heading[c], efp, eip, obs, tmp, steered)
        heading[c] = steered
        trial[i] = X[i] + efp[STEP] * heading[c]
    total = eip[TOTAL_ENERGY] == 1 or not eip[DEFLECTED]  # plain SA anneals on U itself
    rep = np.zeros(d)
    for c in range(count):
        i = due[c]
        after = potential(trial, i, _goal_of(trial, i, goal, offsets, es), h[i], tau[i], offsets,
                          lap, obs, fp, ip, total, cell, buf, work, rep)  # fmt: skip
        before = potential(X, i, _goal_of(X, i, goal, offsets, es), h[i], tau[i], offsets, lap,
                           obs, fp, ip, total, cell, buf, work, rep)  # fmt: skip
        change = after - before
        u = uniform(rng)
        metropolis = change <= 0 or u < np.exp(-max(change, 0.0) / es[REALS][i, TEMPERATURE])
        if clear[c] and metropolis:
            es[REALS][i, PHI] += theta[c]
            es[VECTORS][HEADING, i] = heading[c]
            es[FLAGS][i, ACCEPTED] += 1
        es[FLAGS][i, ITERATIONS] += 1
        es[REALS][i, TEMPERATURE] *= efp[BETA]


@inline
def update(k, X, goal, goals, in_zone, att, rep, others, u, es, efp, eip, starts, field_args,
           gamma, v_max, a_max, tmp):  # fmt: skip
    """[`Escape.update`][swarmfield.method.escape.Escape.update] at step ``k``: detection, starts
    and ends of escapes, the annealing, and the escaping UAVs' velocities written into ``u``;
    ``others`` is the separation force, which an escaping UAV keeps obeying; ``tmp`` is
    [`probe`][]."""
    offsets, _, obs, fp, ip, _, _ = field_args
    n, d = X.shape
    vec, marks = tmp[2], tmp[3]
    stalled, due = marks[STALLED], marks[DUE]
    active, flown, last = es[FLAGS][:, ACTIVE], es[REALS][:, FLOWN], es[VECTORS][LAST]
    _push(es, X, stalled, efp[STALL_DISTANCE])
    for i in range(n):
        if active[i]:
            flown[i] += distance(X[i], last[i])
        for a in range(d):
            last[i, a] = X[i, a]
    if eip[TRAIL_FOLLOW]:
        _track(es, X, offsets, efp, eip, obs, tmp)
    for i in range(n):
        if not active[i]:
            continue
        trap, a_vec = es[VECTORS][TRAP, i], es[VECTORS][A, i]
        if _escaped(X[i], trap, a_vec, goals[i], efp, eip, obs, tmp):
            # nearer the trap than a stall's distance, it has not left it: caught
            _finish(es, k, i, 1 if distance(X[i], trap) >= efp[STALL_DISTANCE] else 3)
        elif (
            stalled[i]  # held against a wall for a window
            or es[REALS][i, TEMPERATURE] < efp[T_MIN]
            or es[FLAGS][i, ITERATIONS] >= eip[MAX_ITERATIONS]
            or flown[i] >= efp[MAX_LENGTH]
        ):
            _finish(es, k, i, 2)
    deflectable_limit = np.pi / efp[C]
    leader_free = False
    for i in range(n):
        free = not active[i] and es[FLAGS][i, ATTEMPTS] < eip[MAX_ATTEMPTS]
        ready = free and in_zone[i] and distance(X[i], goals[i]) > efp[GOAL_MARGIN]
        trapped = ready and stalled[i]
        if trapped and eip[DEFLECTED]:  # the rule needs theta_c > pi / c (section 3.3)
            trapped = _angle(rep[i], att[i]) > deflectable_limit
        if trapped:
            _start(es, k, X, i, att[i], rep[i], goals[i], -1.0, efp, eip, starts, obs, tmp)
        if i == 0:
            leader_free = ready and not trapped
    if eip[LOOKAHEAD] and es[COUNTS][PUSHED] % eip[EVERY] == 0 and leader_free:
        # The leader only; directions from the predicted trap, the speed from where it is.
        f_att, f_rep = vec[LOOK_ATT], vec[LOOK_REP]
        if _look_ahead(X, goals[0], field_args, efp, eip, tmp, f_att, f_rep):
            _start(es, k, X, 0, f_att, f_rep, goals[0], norm(att[0]), efp, eip, starts, obs, tmp)
    count = 0
    for i in range(n):
        if active[i] and (eip[PER_EULER_STEP] or flown[i] >= efp[STEP] * es[FLAGS][i, ITERATIONS]):
            due[count] = i
            count += 1
    while count:  # one iteration per `step` of path flown (or per Euler step, as printed)
        _iterate(es, X, due, count, goal, field_args, efp, eip, tmp)
        if eip[PER_EULER_STEP]:
            break
        kept = 0
        for c in range(count):
            if flown[due[c]] >= efp[STEP] * es[FLAGS][due[c], ITERATIONS]:
                due[kept] = due[c]
                kept += 1
        count = kept
    steered, force = vec[STEERED], vec[FORCE]
    for i in range(n):
        if active[i]:
            _steer(X[i], es[VECTORS][HEADING, i], efp, eip, obs, tmp, steered)
            for a in range(d):
                force[a] = es[REALS][i, MAGNITUDE] * steered[a]
                if eip[WITH_REPULSION]:
                    force[a] = force[a] + rep[i, a]
                if ip[SEPARATION]:
                    force[a] = force[a] + others[i, a]
            if ip[DIRECTION] == 2:  # cruise: an escape flies at the speed bound
                cruise_row(force, np.inf, v_max[i], a_max[i], ip[LIMIT_A], fp, u[i])
            else:
                control_row(force, gamma[i], ip, u[i])


@lean
def suspended(X, es, eip, lap, obs, keep, tmp):
    """[`Escape.suspended`][swarmfield.method.escape.Escape.suspended] as flags over the Laplacian's
    entries: ``keep`` false for an entry whose link is cut; returns whether any is."""
    lap_ptr, lap_idx, _ = lap
    keep[:] = True
    if not eip[ON] or eip[SUSPEND] == 2:
        return False
    flags = es[FLAGS]
    cut = False
    for i in range(X.shape[0]):
        for e in range(lap_ptr[i], lap_ptr[i + 1]):
            j = lap_idx[e]
            if j == i:
                continue
            if eip[SUSPEND] == 0:
                apart_i = flags[i, ACTIVE] | flags[i, FOLLOWING]
                apart_j = flags[j, ACTIVE] | flags[j, FOLLOWING]
                keep[e] = not (apart_i or apart_j)
            else:  # blocked: the straight line between the two runs through an obstacle
                keep[e] = segment_clear(X[min(i, j)], X[max(i, j)], 0.0, obs, tmp[0], tmp[1],
                                        tmp[2][HERE : HERE + 1])  # fmt: skip
            cut = cut or not keep[e]
    return cut


def settings(scenario: Scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The real and integer settings of ``planner.escape`` and the start turns (radians),
    as the kernels read them; ``ON`` is 0 for a planner without an escape."""
    from swarmfield.method.planners import PLANNERS

    deflected = PLANNERS[scenario.planner.name].deflected  # type: ignore[attr-defined]
    s = scenario.planner.escape
    steps = s.stall_steps(scenario.sim.dt, scenario.limit("v_max"))
    efp = np.array(
        [s.stall_distance, s.goal_margin, s.t0, s.beta, s.t_min, s.step, s.max_length,
         s.clearance + float(scenario.radius.max()), s.min_distance, s.c, np.radians(s.theta0),
         np.inf if s.max_rotation is None else np.radians(s.max_rotation)],
        dtype=float,
    )  # fmt: skip
    eip = np.array(
        [deflected is not None, bool(deflected), s.detection == "lookahead", s.max_iterations,
         s.max_attempts, s.step_mode == "controller", s.stop_turning, RULES[s.direction_rule],
         s.energy == "total", s.slide, s.with_repulsion, s.escape_test == "angle",
         SUSPEND_CODES[s.suspend_links], s.follow == "trail",
         max(1, steps), int(np.ceil(s.lookahead / s.step)),
         int(np.ceil(s.max_length / s.step))],
        dtype=np.int64,
    )  # fmt: skip
    return efp, eip, np.radians(np.asarray(s.start_turns, dtype=float))


def state(scenario: Scenario, rng: np.random.Generator, on: bool, events: int) -> tuple:
    """A run's escape state at its start, room for ``events`` escape events (all arrays
    empty-sized for a planner without an escape, ``on`` false)."""
    n, d = scenario.n, scenario.dim
    steps = scenario.planner.escape.stall_steps(scenario.sim.dt, scenario.limit("v_max"))
    half = max(1, max(2, steps) // 2) if on else 1
    trail = np.zeros((MAX_TRAIL if on else 1, d))
    trail[0] = scenario.start[0]
    vectors = np.zeros((8, n, d))
    vectors[LAST] = scenario.start
    reals = np.zeros((n, 6))
    reals[:, PHI_CAP] = np.inf
    return (
        np.zeros((n, 8), dtype=np.int64), reals, vectors,
        np.zeros((2 * half if on else 1, n, d)), trail, np.array([0, 1, 0, 0], dtype=np.int64),
        rng_words(rng), np.zeros((events, 6), dtype=np.int64), np.zeros((events, 3 + d)),
    )  # fmt: skip


def events(es: tuple, scenario: Scenario) -> list[dict[str, Any]]:
    """The escape events of a finished run, as the numpy engine records them."""
    from swarmfield.method.planners import PLANNERS

    deflected = bool(PLANNERS[scenario.planner.name].deflected)  # type: ignore[attr-defined]
    dt, d = scenario.sim.dt, scenario.dim
    ev, real = es[EV_INT], es[EV_REAL]
    out = []
    for row in range(int(es[COUNTS][N_EVENTS])):
        start, end = int(ev[row, EV_START]), int(ev[row, EV_END])
        out.append(
            {
                "kind": "escape",
                "uav": int(ev[row, EV_UAV]) + 1,
                "t_start": round(start * dt, 12),
                "t_end": None if end < 0 else round(end * dt, 12),
                "strategy": "deflected" if deflected else "random",
                "direction": _sense_name(float(real[row, EV_SENSE]), d, deflected),
                "start_turn": float(np.degrees(real[row, EV_PHI])),
                "trap": real[row, EV_TRAP:].tolist(),
                "outcome": OUTCOMES[int(ev[row, EV_OUTCOME])],
                "iterations": int(ev[row, EV_ITERATIONS]),
                "accepted": int(ev[row, EV_ACCEPTED]),
                "path": float(real[row, EV_PATH]),
            }
        )
    return out
