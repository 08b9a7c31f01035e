"""Figures of merit computed from a [`Result`][swarmfield.results.result.Result]; pure functions."""

from __future__ import annotations

import hashlib
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.spatial import cKDTree

from swarmfield.method.control import Controller
from swarmfield.method.escape import escape_counts
from swarmfield.model.routes import shortest_paths

if TYPE_CHECKING:
    from swarmfield.model.scenario import Scenario
    from swarmfield.results.result import Result

#: A follower is back in its slot when within this distance of ``X_1 - D_i``.
SLOT_TOLERANCE = 0.05
#: Pair distances [`uav_separation`][] evaluates at once (frames x pairs).
_PAIR_CHUNK = 2_000_000
#: Up to this many UAVs [`uav_separation`][] takes every pair of every frame, for less than
#: its k-d trees cost.
_EVERY_PAIR = 32
#: Widening of the k-d tree's search radii, far beyond the rounding of its distances.
_SLACK = 1.0 + 1e-9
#: Shortest paths of the last worlds measured, by world and end points (the runs of a study
#: over planner settings share them); at most `_SHORTEST_KEPT`, the oldest dropped first.
_SHORTEST: dict[bytes, np.ndarray] = {}
_SHORTEST_KEPT = 16


def uav_separation(X: np.ndarray, radii: np.ndarray) -> tuple[float | None, float | None]:
    """Smallest distance between two UAV centres and smallest gap between two UAV bodies
    (centre distance minus both radii) over the recorded frames.

    Parameters
    ----------
    X
        Positions ``(T, n, d)``, finite.
    radii
        Body radii ``(n,)``, none negative.

    Returns
    -------
    distance, gap
        The two minima over every pair of every frame, the gap negative where bodies
        overlapped; ``(None, None)`` for a single UAV.

    Notes
    -----
    Up to `_EVERY_PAIR` UAVs every pair of every frame is measured. Beyond, the frames are
    taken in blocks, using that no pair's distance changes between two frames by more than
    twice the largest step a UAV made between them (the drift). A k-d tree of a block's first
    frame gives that frame's nearest-neighbour distance ``delta`` and the pairs that can still
    lower a minimum (centres within ``min(best distance, delta)``, or within
    ``min(best gap, delta) + 2 max r``), widened by a margin ``(delta + 2 max r) / 2``; the
    block runs until the drift reaches the margin, so the pair that sets a minimum anywhere
    in it (never above its first frame's) is among them. Their distances in all the block's
    frames are one array, as those of every pair are for a few UAVs (in pieces of at most
    `_PAIR_CHUNK`), so both ways give the same figures to the last bit. A block costs one
    tree and ``O(n)`` pairs while the bodies do not crowd (few centres within
    ``1.5 (delta + 2 max r)`` of any one): ``O(T n log n)`` in all, and far less where the
    UAVs move little between recorded frames.
    """
    frames, n, _ = X.shape
    if n < 2:
        return None, None
    if n <= _EVERY_PAIR:
        return _pair_minima(X, radii, *np.triu_indices(n, k=1))
    reach = 2.0 * float(radii.max())
    moves = np.diff(X, axis=0)
    steps = np.sqrt(np.einsum("tnd,tnd->tn", moves, moves)).max(axis=1)
    drift = np.concatenate([[0.0], np.cumsum(2.0 * steps)])
    best_distance = best_gap = np.inf
    k = 0
    while k < frames:
        tree = cKDTree(X[k])
        nearest = float(tree.query(X[k], k=2)[0][:, 1].min())
        margin = (nearest + reach) / 2.0
        radius = max(min(best_distance, nearest), min(best_gap, nearest) + reach) + margin
        i, j = tree.query_pairs(radius * _SLACK, output_type="ndarray").T
        end = int(np.searchsorted(drift, drift[k] + margin, side="right"))
        distance, gap = _pair_minima(X[k:end], radii, i, j)
        best_distance, best_gap = min(best_distance, distance), min(best_gap, gap)
        k = end
    return best_distance, best_gap


def _pair_minima(
    X: np.ndarray, radii: np.ndarray, i: np.ndarray, j: np.ndarray
) -> tuple[float, float]:
    """Smallest distance and smallest gap of the pairs ``(i, j)`` over the frames ``X``
    (``inf`` without pairs), in pieces of at most `_PAIR_CHUNK` distances."""
    distance = gap = np.inf
    sums = radii[i] + radii[j]
    frames = max(1, _PAIR_CHUNK // max(i.size, 1))
    for s in range(0, X.shape[0], frames):
        step = X[s : s + frames, i] - X[s : s + frames, j]
        d = np.sqrt(np.einsum("tpd,tpd->tp", step, step))
        distance = min(distance, float(d.min(initial=np.inf)))
        gap = min(gap, float((d - sums).min(initial=np.inf)))
    return distance, gap


def reformation_time(result: Result, tolerance: float = SLOT_TOLERANCE) -> float | None:
    """Time from the last UAV leaving every influence zone until every follower is within
    ``tolerance`` of its slot ``X_1 - D_i``.

    ``None`` if no UAV ever entered a zone, if one is still in a zone at the end, or if the
    formation never closes up again.
    """
    busy = result.in_zone.any(axis=1)
    if not busy.any():
        return None
    last = int(np.flatnonzero(busy)[-1])
    if last + 1 >= busy.size:
        return None
    after = result.scenario.formation_model.slot_error(result.X[last + 1 :]).max(axis=1)
    closed = np.flatnonzero(after < tolerance)
    if closed.size == 0:
        return None
    return float(result.t[last + 1 + closed[0]] - result.t[last + 1])


def formation_error(
    X: np.ndarray, goals: np.ndarray, in_zone: np.ndarray
) -> tuple[float | None, float | None]:
    """RMS and max of the followers' ``||X_i - X_gi||`` (their distance from their slots
    ``X_1 - D_i``) over the recorded frames after the last one in which any UAV was inside an
    obstacle's influence zone (all frames if none ever was).

    ``(None, None)`` for a single UAV or when a UAV is still in a zone at the end. The leader
    is left out: its ``X_g1`` is the goal, not a place in the formation.
    """
    if X.shape[1] < 2:
        return None, None
    busy = np.flatnonzero(in_zone.any(axis=1))
    first = 0 if busy.size == 0 else int(busy[-1]) + 1
    if first >= X.shape[0]:
        return None, None
    error = np.linalg.norm(X[first:, 1:] - goals[first:, 1:], axis=-1)
    return float(np.sqrt(np.mean(error**2))), float(error.max())


def connectivity(X: np.ndarray, edges: np.ndarray, comm_range: float | None) -> float | None:
    """Fraction of the recorded frames in which every link of the graph is no longer than
    ``comm_range``; ``None`` without a range or without links."""
    if comm_range is None or edges.shape[0] == 0:
        return None
    length = np.linalg.norm(X[:, edges[:, 0]] - X[:, edges[:, 1]], axis=-1)
    return float(np.mean((length <= comm_range).all(axis=1)))


def path_ratios(result: Result) -> tuple[list[float] | None, str | None]:
    """Each UAV's path length over the shortest obstacle-free path from its start to its final
    slot ``X_g1 - D_i`` ([`swarmfield.model.routes.shortest_paths`][]) around the obstacles that do
    not move (a moving obstacle has no fixed detour); 1 is a perfect path.

    In 3D (and in 2D beyond the visibility graph's corners) the yardstick is the grid search's
    route, an obstacle-free path never shorter than the shortest one, so the ratio is then an
    estimate that errs low (see [`swarmfield.model.routes`][]).

    Returns the ratios, or ``None`` and the reason: the run did not reach the goal (its paths
    are not complete), or there is no yardstick (too many paths for the grid search).
    """
    sc = result.scenario
    if not result.reached:
        return None, "the goal was not reached, so the paths are not complete"
    f = sc.formation_model
    try:
        shortest = _shortest_paths(sc, f.goal - f.offsets)
    except ValueError as err:
        return None, f"no shortest-path estimate: {err}"
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(shortest > 0, result.path_length / shortest, 1.0)
    return [float(r) for r in ratio], None


def _shortest_paths(sc: Scenario, ends: np.ndarray) -> np.ndarray:
    """[`swarmfield.model.routes.shortest_paths`][] from the scenario's starts to ``ends``
    round its obstacles that do not move, remembered by the obstacles and end points."""
    h = hashlib.blake2b(digest_size=16)
    for spec in sc.obstacles:
        if spec.motion is None:
            h.update(spec.shape.model_dump_json().encode())
    for points in (sc.start, ends):
        h.update(np.ascontiguousarray(points, dtype=float).tobytes())
    key = h.digest()
    if key not in _SHORTEST:
        if len(_SHORTEST) >= _SHORTEST_KEPT:
            del _SHORTEST[next(iter(_SHORTEST))]
        _SHORTEST[key] = shortest_paths(sc.static_world, sc.start, ends)
    return _SHORTEST[key].copy()


def final_deviation(result: Result) -> np.ndarray:
    """``V_i = X_i - X_gi`` at the last recorded frame, ``(n, d)``."""
    return result.X[-1] - result.goals[-1]


def summary(result: Result) -> dict[str, Any]:
    """The contents of ``summary.json``: plain JSON types only."""
    sc = result.scenario
    dev = final_deviation(result)
    clearance = result.min_obstacle_clearance
    escapes, failures = escape_counts(result.events)
    ratios, ratio_note = path_ratios(result)
    error_rms, error_max = formation_error(result.X, result.goals, result.in_zone)
    distance, gap = uav_separation(result.X, sc.radius)
    return {
        "scenario": sc.name,
        "status": result.status.value,
        "reached": result.reached,
        "message": result.message,
        "t_end": result.t_end,
        "steps": result.steps,
        "dt": sc.sim.dt,
        "planner": sc.planner.name,
        "controller": Controller.of(sc.planner.controller).label,
        "n_uavs": sc.n,
        "dim": sc.dim,
        "seed": sc.seed,
        "leader_final_deviation": dev[0].tolist(),
        "final_deviation": dev.tolist(),
        "max_final_deviation": float(np.linalg.norm(dev, axis=1).max()),
        "min_obstacle_clearance": float(clearance) if np.isfinite(clearance) else None,
        "min_uav_distance": distance,
        "collisions": result.collisions,
        "uav_collisions": result.uav_collisions,
        "min_uav_gap": gap,
        "path_length": result.path_length.tolist(),
        "path_ratio": ratios,
        "path_ratio_note": ratio_note,
        "reformation_time": reformation_time(result),
        "formation_error_rms": error_rms,
        "formation_error_max": error_max,
        "connectivity": connectivity(result.X, sc.formation_model.edges, sc.formation.comm_range),
        "escapes": escapes,
        "escape_failures": failures,
        "diverged_step": result.diverged_step,
        "events": result.events,
        "wall_time_s": result.wall_time_s,
        "engine": result.engine,
    }
