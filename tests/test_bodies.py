"""UAV bodies, separation and vehicle limits: the maths of the separation field, collisions
between bodies, and limits that the recorded motion never exceeds."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from conftest import PAPER_41, SCENARIOS, single_uav
from swarmfield.engine.simulate import simulate
from swarmfield.errors import ScenarioError
from swarmfield.method.fields.separation import separation, separation_potential
from swarmfield.model.bodies import pairs_within
from swarmfield.model.scenario import load_scenario, scenario_from_dict
from swarmfield.results.result import Status


def _config(rng, n=12, d=2):
    X = rng.uniform(0, 3, size=(n, d))
    radii = rng.uniform(0.0, 0.1, size=n)
    return X, radii


@pytest.mark.parametrize("d", [2, 3])
def test_separation_is_minus_the_gradient_of_its_potential(rng, d):
    X, radii = _config(rng, d=d)
    F = separation(X, radii, radius=1.0, gain=0.7)
    h = 1e-6
    numeric = np.zeros_like(X)
    for i in range(X.shape[0]):
        for k in range(d):
            up, down = X.copy(), X.copy()
            up[i, k] += h
            down[i, k] -= h
            numeric[i, k] = -(
                separation_potential(up, radii, 1.0, 0.7)
                - separation_potential(down, radii, 1.0, 0.7)
            ) / (2 * h)
    np.testing.assert_allclose(F, numeric, rtol=1e-5, atol=1e-6 * np.abs(F).max())
    assert np.abs(F).max() > 0


def test_separation_is_equal_and_opposite_translation_invariant_and_zero_beyond_r(rng):
    X, radii = _config(rng)
    F = separation(X, radii, 1.0, 2.0)
    np.testing.assert_allclose(F.sum(axis=0), 0.0, atol=1e-9 * np.abs(F).max())
    np.testing.assert_allclose(separation(X + np.array([5.0, -3.0]), radii, 1.0, 2.0), F, rtol=1e-9)
    far = np.array([[0.0, 0.0], [1.3, 0.0]])
    assert not separation(far, np.array([0.1, 0.2]), 1.0, 2.0).any()  # gap 1.0: at R
    near = np.array([[0.0, 0.0], [1.29, 0.0]])
    push = separation(near, np.array([0.1, 0.2]), 1.0, 2.0)
    assert push[0, 0] < 0 < push[1, 0] and push[0, 1] == 0


def test_coincident_uavs_are_pushed_apart_deterministically():
    X = np.array([[1.0, 1.0], [1.0, 1.0], [5.0, 5.0]])
    a = separation(X, np.zeros(3), 1.0, 1.0)
    b = separation(X.copy(), np.zeros(3), 1.0, 1.0)
    np.testing.assert_array_equal(a, b)
    assert np.isfinite(a).all() and np.linalg.norm(a[0]) > 0
    np.testing.assert_allclose(a[0], -a[1])
    assert not a[2].any()


def test_pairs_come_from_the_tree_and_match_brute_force(rng):
    X = rng.uniform(0, 10, size=(300, 2))
    i, j = pairs_within(X, 0.7)
    d = np.linalg.norm(X[:, None] - X[None], axis=-1)
    want = {(a, b) for a, b in zip(*np.nonzero(np.triu(d <= 0.7, k=1)), strict=True)}
    assert set(zip(i.tolist(), j.tolist(), strict=True)) == want


def _crossing(collision="record", **planner):
    """Two UAVs whose paths cross: the follower starts 2 ahead of the leader, its slot is 2
    behind, so it must pass the leader (0.1 to one side)."""
    data = {
        "sim": {"dt": 1e-3, "t_max": 8.0, "tol": 0.01, "collision": collision},
        "uavs": {"start": [[0.0, 0.0], [2.0, 0.1]], "gamma": 1.0, "radius": 0.3},
        "formation": {"goal": [10.0, 0.0], "offsets": [[0, 0], [2.0, 0.0]], "edges": [[1, 2]]},
        "planner": {"name": "aapf", "controller": {"s": "sat", "phi": "linear"}, **planner},
    }
    return scenario_from_dict(data)


def test_bodies_that_cross_are_counted_and_stop_the_run_when_asked():
    r = simulate(_crossing())
    s = r.summary()
    assert s["uav_collisions"] >= 1 and s["min_uav_gap"] < 0
    assert s["min_uav_gap"] == pytest.approx(s["min_uav_distance"] - 0.6)
    stop = simulate(_crossing(collision="stop"))
    assert stop.status is Status.COLLISION and "UAVs 1 and 2 overlap" in stop.message


def test_overlapping_starts_are_refused_before_the_run():
    data = _crossing().model_dump()
    data["uavs"]["start"] = [[0.0, 0.0], [0.5, 0.1]]
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict(data)
    assert str(err.value) == (
        "scenario: uavs.start[1] (UAV 2): 0.51 from UAV 1's start, closer than their body radii "
        "0.3 + 0.3 (uavs.radius); the bodies overlap"
    )
    data["uavs"]["radius"] = [0.0]  # points may share a start (4.3's paper starts do)
    data["uavs"]["start"] = [[0.0, 0.0], [0.0, 0.0]]
    scenario_from_dict(data)


def test_separation_keeps_the_bodies_apart_and_the_goal_is_still_reached():
    r = simulate(_crossing(separation={"radius": 1.0, "gain": 2.0}))
    s = r.summary()
    assert r.reached and s["uav_collisions"] == 0 and s["min_uav_gap"] > 0


def test_the_paper_scenarios_are_unchanged_without_radius_or_separation():
    sc = scenario_from_dict(copy.deepcopy(PAPER_41))
    assert not sc.radius.any() and sc.planner.separation is None
    r = simulate(sc)
    assert r.uav_collisions == 0 and r.summary()["min_uav_gap"] == r.summary()["min_uav_distance"]


def test_coincident_paper_starts_with_separation_run_deterministically():
    sets = ["planner.separation.radius=0.5", "planner.separation.gain=0.5", "sim.t_max=0.05"]
    sc = load_scenario(SCENARIOS / "paper-4.3-left-open.yaml", sets)
    starts = np.unique(sc.start, axis=0)
    assert len(starts) < sc.n  # two pairs share a start point
    a, b = simulate(sc), simulate(sc)
    np.testing.assert_array_equal(a.X, b.X)
    assert np.isfinite(a.X).all()
    assert len(np.unique(a.X[-1].round(9), axis=0)) == sc.n  # pushed apart


def test_a_body_touching_an_obstacle_is_a_collision():
    base = copy.deepcopy(PAPER_41)
    base["uavs"]["start"] = [[1, 11.6], [1, 16], [1, 4], [1, 21], [1, 1]]
    base["planner"]["k_rep"] = 0.0  # fly straight past the circle, 0.1 off its surface
    base["planner"]["name"] = "apf"
    base["sim"]["collision"] = "record"
    points = simulate(scenario_from_dict(base))
    base["uavs"]["radius"] = 0.3
    bodies = simulate(scenario_from_dict(base))
    assert 0 < points.min_obstacle_clearance < 0.3
    assert points.collisions == 0 and bodies.collisions >= 1


@pytest.mark.parametrize("limits", [{"v_max": 3.0}, {"v_max": 3.0, "a_max": 20.0}])
def test_recorded_motion_never_exceeds_the_vehicle_limits(limits):
    data = single_uav([0.0, 0.0], [5.0, 0.0], k_att0=3.0)
    data["uavs"].update(limits)
    r = simulate(scenario_from_dict(data))
    free = simulate(scenario_from_dict(single_uav([0.0, 0.0], [5.0, 0.0], k_att0=3.0)))
    speed = np.linalg.norm(r.u[:, 0], axis=1)
    assert r.reached and speed.max() <= 3.0 * (1 + 1e-12)
    assert np.linalg.norm(free.u[:, 0], axis=1).max() > 3.0  # the limit did bind
    assert r.t_end > free.t_end
    if "a_max" in limits:
        accel = np.linalg.norm(np.diff(r.u[:, 0], axis=0), axis=1) / r.scenario.sim.dt
        assert accel.max() <= 20.0 * (1 + 1e-9) and speed[0] == pytest.approx(0.0, abs=1e-2)


def test_bench_rows_from_batches_are_the_runs_alone():
    """``run_bench`` sends its runs in tasks of ``BATCH_RUNS`` through ``simulate_batch`` on
    two worker processes; every row is the row of the same run alone, in order, a refused
    world (index 5 with bodies of 0.15) included and a task left part-full."""
    from swarmfield.studies.rows import BATCH_RUNS, result_row, validated
    from swarmfield.studies.traps import run_bench, spec_name, trap_world

    sets = ["uavs.radius=0.15", "sim.t_max=0.05"]
    rows = list(run_bench(["sa-apf", "dsa-aapf"], 7, 0, jobs=2, sets=sets))
    assert len(rows) == 14 and len(rows) % BATCH_RUNS
    for k, row in enumerate(rows):
        index, planner = k // 2, ("sa-apf", "dsa-aapf")[k % 2]
        assert (row["index"], row["planner"]) == (index, planner)
        spec, data = trap_world(0, index)
        alone = validated(data, [*sets, f"planner.name={planner}"], spec_name(spec))
        expected = alone if isinstance(alone, dict) else result_row(simulate(alone))
        expected.pop("wall_time_s", None)  # the one figure that is not the run's
        assert {key: row[key] for key in expected} == expected
    assert [r["index"] for r in rows if r["status"] == "refused"] == [5, 5]


def test_a_world_the_overrides_refuse_is_a_row_not_the_end_of_a_batch(tmp_path):
    import pyarrow.parquet as pq

    from swarmfield.studies.rows import RunsWriter, bench_table
    from swarmfield.studies.traps import run_bench

    sets = ["uavs.radius=0.15", "sim.t_max=0.01"]
    rows = list(run_bench(["dsa-aapf"], 6, 0, jobs=1, sets=sets))
    refused = [r for r in rows if r["status"] == "refused"]
    assert [r["index"] for r in refused] == [5]  # UAV 5 starts 0.048 from a wall
    assert "within the body radius 0.15" in refused[0]["refused"]
    with RunsWriter(tmp_path / "runs.parquet", every=2) as runs:  # a refused row first
        for row in [refused[0], *rows]:
            runs.add(row)
    table = pq.read_table(tmp_path / "runs.parquet")
    assert table.num_rows == 7 and table.column("status").to_pylist()[0] == "refused"
    summary = bench_table(rows)[0]
    assert summary["refused"] == 1 and summary["runs"] == 5
