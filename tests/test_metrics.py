"""Metrics computed from results, against brute-force versions."""

from __future__ import annotations

import numpy as np

from conftest import make
from swarmfield import metrics
from swarmfield.simulate import simulate


def test_min_uav_distance_equals_brute_force(rng):
    X = rng.normal(size=(30, 7, 2))
    want = min(
        np.linalg.norm(X[t, i] - X[t, j])
        for t in range(30)
        for i in range(7)
        for j in range(i + 1, 7)
    )
    assert metrics.min_uav_distance(X) == want
    assert metrics.min_uav_distance(X[:, :1]) is None


def test_min_uav_distance_chunks_large_swarms(rng, monkeypatch):
    X = rng.normal(size=(9, 20, 3))
    whole = metrics.min_uav_distance(X)
    monkeypatch.setattr(metrics, "_PAIR_CHUNK", 1)
    assert metrics.min_uav_distance(X) == whole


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
