"""Metrics computed from results, against brute-force versions."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import make
from swarmfield.engine.simulate import simulate
from swarmfield.results import metrics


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
