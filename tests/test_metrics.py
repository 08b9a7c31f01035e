"""Metrics computed from results, against brute-force versions."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import make
from swarmfield.engine.simulate import simulate
from swarmfield.results import metrics


@pytest.fixture(params=["as shipped", "trees only"])
def search(request, monkeypatch):
    """`metrics.uav_separation` as shipped (every pair up to `_EVERY_PAIR` UAVs, k-d trees
    beyond), and with the k-d trees from two UAVs on."""
    if request.param == "trees only":
        monkeypatch.setattr(metrics, "_EVERY_PAIR", 1)


def separation_by_loop(X, radii):
    """`metrics.uav_separation` the slow way: every pair of every frame, one at a time, with
    the same arithmetic (``einsum`` sums ``d = 3`` squares in its own order)."""
    frames, n, _ = X.shape
    if n < 2:
        return None, None
    distance = gap = np.inf
    for t in range(frames):
        for i in range(n):
            for j in range(i + 1, n):
                step = X[t, i] - X[t, j]
                d = float(np.sqrt(np.einsum("d,d->", step, step)))
                distance = min(distance, d)
                gap = min(gap, d - float(radii[i] + radii[j]))
    return distance, gap


def random_frames(rng, frames, n, dim, kind):
    """Positions ``(frames, n, dim)``: a smooth random walk, independent scatters, points on a
    coarse grid (so that many pairs tie and some coincide), or a still crowd that the last two
    UAVs fly through head-on, passing close to each other between two frames' trees."""
    if kind == "walk":
        start = rng.uniform(0, 10, size=(1, n, dim))
        return start + np.cumsum(rng.normal(scale=0.01, size=(frames, n, dim)), axis=0)
    if kind == "scatter":
        return rng.uniform(0, 3, size=(frames, n, dim))
    if kind == "grid":
        return rng.integers(0, 4, size=(frames, n, dim)).astype(float)
    X = np.repeat(rng.uniform(0, 10, size=(1, n, dim)), frames, axis=0)
    if n >= 2:
        phase = np.linspace(-1, 1, frames)[:, None]
        course = rng.normal(size=dim) * 20
        X[:, -1] = 5 + phase * course
        X[:, -2] = 5 - phase * course + rng.normal(scale=0.1, size=dim)
    return X


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("kind", ["walk", "scatter", "grid", "flyby"])
@pytest.mark.usefixtures("search")
def test_uav_separation_equals_the_loop_over_every_pair(rng, dim, kind):
    for n in (1, 2, 3, 7, 12 if kind == "flyby" else 40):
        X = random_frames(rng, int(rng.integers(1, 300 if kind == "flyby" else 25)), n, dim, kind)
        if n > 2:
            X[: len(X) // 2, 1] = X[: len(X) // 2, 2]  # two UAVs coincide for a while
        for radii in (
            np.zeros(n),
            np.full(n, 0.3),
            rng.uniform(0, 0.5, size=n),
            np.where(rng.random(n) < 0.2, 5.0, 0.01),  # a few bodies far larger than the rest
        ):
            assert metrics.uav_separation(X, radii) == separation_by_loop(X, radii)


@pytest.mark.usefixtures("search")
def test_uav_separation_finds_a_near_miss_between_two_trees(rng):
    """Two UAVs fly at each other beside a still row of points spaced 1 apart and turn back at
    a random frame, their bodies' gap then a little under the row's: the closest approach
    falls between two of the k-d trees, which must foresee it."""
    t = np.arange(100.0)
    for trial in range(60):
        radii = np.zeros(6)
        radii[4:] = [(0, 0), (0.3, 0.5), (1, 1), tuple(rng.uniform(0, 1, 2))][trial % 4]
        turn, miss = rng.uniform(0, 80), rng.uniform(0.5, 1) + radii[4] + radii[5]
        X = np.zeros((t.size, 6, 2))
        X[:, :4, 0] = np.arange(4.0)
        X[:, 4, 0] = 10 - 0.05 * np.abs(t - turn)
        X[:, 5, 0] = 10 + miss + 0.05 * np.abs(t - turn)
        X[:, 4:, 1] = 10
        assert metrics.uav_separation(X, radii) == separation_by_loop(X, radii)


@pytest.mark.usefixtures("search")
def test_uav_separation_of_coincident_and_still_uavs(rng):
    X = np.zeros((5, 3, 2))  # three UAVs in one place, never moving
    assert metrics.uav_separation(X, np.array([0.1, 0.2, 0.4])) == (0.0, -(0.2 + 0.4))
    X = np.repeat(rng.uniform(0, 10, size=(1, 30, 3)), 50, axis=0)  # still: one tree for all
    radii = rng.uniform(0, 1, size=30)
    assert metrics.uav_separation(X, radii) == separation_by_loop(X[:1], radii)


@pytest.mark.usefixtures("search")
def test_uav_separation_in_pieces(rng, monkeypatch):
    X = random_frames(rng, 30, 12, 3, "walk")
    radii = rng.uniform(0, 0.2, size=12)
    whole = metrics.uav_separation(X, radii)
    assert whole == separation_by_loop(X, radii)
    monkeypatch.setattr(metrics, "_PAIR_CHUNK", 1)
    assert metrics.uav_separation(X, radii) == whole


def test_reformation_time_by_hand():
    r = simulate(make())
    t = metrics.reformation_time(r)
    busy = r.in_zone.any(axis=1)
    last = np.flatnonzero(busy)[-1]
    err = r.scenario.formation_model.slot_error(r.X).max(axis=1)
    first = next(j for j in range(last + 1, len(r.t)) if err[j] < metrics.SLOT_TOLERANCE)
    assert t == r.t[first] - r.t[last + 1]
    assert 0 < t < r.t_end


def test_reformation_time_is_none_without_obstacles():
    r = simulate(make(obstacles=[], sim={"dt": 1e-4, "t_max": 0.05}))
    assert metrics.reformation_time(r) is None
    assert r.summary()["min_obstacle_clearance"] is None


def test_formation_error_counts_followers_after_the_last_zone_by_hand():
    from swarmfield.results.metrics import formation_error

    X = np.zeros((4, 3, 2))
    goals = np.zeros((4, 3, 2))
    X[:, 0] = [[9.0, 0.0]] * 4  # the leader far from its goal: not a formation error
    X[2, 1] = [3.0, 4.0]  # frame 2: UAV 2 is 5 from its slot
    X[3, 2] = [0.0, 1.0]  # frame 3: UAV 3 is 1 from its slot
    in_zone = np.zeros((4, 3), dtype=bool)
    in_zone[1, 2] = True  # frames 0-1 do not count
    rms, worst = formation_error(X, goals, in_zone)
    assert worst == 5.0 and rms == pytest.approx(np.sqrt((25 + 1) / 4))
    in_zone[3, 0] = True  # still in a zone at the end
    assert formation_error(X, goals, in_zone) == (None, None)


def test_connectivity_is_the_fraction_of_frames_with_every_link_in_range():
    from swarmfield.results.metrics import connectivity

    X = np.array([[[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]], [[0.0, 0.0], [3.0, 0.0], [4.0, 0.0]]])
    edges = np.array([[0, 1], [1, 2]])
    assert connectivity(X, edges, 1.5) == 0.5
    assert connectivity(X, edges, 3.0) == 1.0
    assert connectivity(X, edges, None) is None
