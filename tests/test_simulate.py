"""The simulation loop: stopping rules, statuses, optional guards, determinism, results on disk."""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import PAPER_41, make, single_uav
from swarmfield.engine.simulate import simulate
from swarmfield.errors import OutputError
from swarmfield.model.scenario import apply_overrides, scenario_from_dict
from swarmfield.results.result import Result, Status


def through_circle(**sim):
    """One UAV flying straight at a circle with no repulsion: it must hit it."""
    data = single_uav(
        [0.0, 0.0], [10.0, 0.0], k_att0=50.0, k_rep=0.0, controller={"s": "sign", "phi": "linear"}
    )
    data["obstacles"] = [{"circle": {"center": [5.0, 0.0], "radius": 1.0}}]
    data["sim"].update(sim)
    return scenario_from_dict(data)


def test_same_scenario_and_seed_give_identical_results():
    sc = make(sim={"dt": 1e-4, "t_max": 0.08})
    a, b = simulate(sc), simulate(sc)
    for name in Result.ARRAYS:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert a.status == b.status and a.t_end == b.t_end


def test_collision_stops_the_run():
    r = simulate(through_circle())
    assert r.status is Status.COLLISION and r.collisions == 1
    assert r.min_obstacle_clearance <= 0
    assert r.X[-1, 0, 0] >= 4.0  # at the surface of the circle, x = 4
    assert "UAV 1 entered an obstacle" in r.message


def test_collision_can_be_recorded_and_the_run_goes_on():
    r = simulate(through_circle(collision="record"))
    assert r.status is Status.GOAL_REACHED
    assert r.collisions == 1 and r.min_obstacle_clearance == pytest.approx(-1.0, abs=0.03)


def test_clearance_guard_keeps_uavs_out():
    r = simulate(through_circle(min_clearance=0.2, t_max=0.2))
    assert r.status is Status.STALLED and r.collisions == 0  # held in front of the circle
    from swarmfield.engine.loop import GUARD_SLACK

    assert r.min_obstacle_clearance >= 0.2 - r.steps * GUARD_SLACK
    assert r.min_obstacle_clearance < 0.201  # it did get close: the guard held it


def test_step_cap_limits_every_displacement():
    cap = 0.01
    r = simulate(make(sim={"dt": 1e-4, "t_max": 0.05, "max_step": cap}))
    steps = np.linalg.norm(np.diff(r.X, axis=0), axis=2)
    assert steps.max() <= cap * (1 + 1e-12)
    assert steps.max() > 0.99 * cap  # the cap was active


def test_divergence_is_reported_with_its_step():
    data = single_uav(
        [0.0, 0.0], [5.0, 0.0], k_att0=100.0, controller={"s": "sign", "phi": "fixed-time"}
    )
    data["sim"].update(dt=0.05)
    r = simulate(scenario_from_dict(data))
    assert r.status is Status.DIVERGED
    assert r.diverged_step is not None and 0 < r.diverged_step < 100
    assert f"step {r.diverged_step}" in r.message
    assert np.isfinite(r.X).all()  # the recorded frames stop before the blow-up


def test_timeout_and_t_end_is_a_whole_number_of_steps():
    r = simulate(make(sim={"dt": 1e-4, "t_max": 0.01}))
    assert r.status is Status.TIMEOUT and r.steps == 100
    assert r.t_end == pytest.approx(0.01)
    assert r.t[-1] == r.t_end and len(r.t) == 101


def test_record_every_subsamples_but_keeps_the_last_frame_and_exact_path():
    full = simulate(make(sim={"dt": 1e-4, "t_max": 0.05}))
    thin = simulate(make(sim={"dt": 1e-4, "t_max": 0.05, "record_every": 7}))
    assert len(thin.t) == len(range(0, full.steps, 7)) + 1
    np.testing.assert_array_equal(thin.X[-1], full.X[-1])
    np.testing.assert_allclose(thin.path_length, full.path_length)
    np.testing.assert_allclose(
        full.path_length, np.linalg.norm(np.diff(full.X, axis=0), axis=2).sum(axis=0)
    )


def test_leader_goal_is_reached_with_small_deviation():
    r = simulate(make())
    assert r.status is Status.GOAL_REACHED
    dev = np.linalg.norm(r.X[-1] - r.goals[-1], axis=1)
    assert dev.max() < 0.01
    prev = np.linalg.norm(r.X[-2] - r.goals[-2], axis=1)
    assert prev.max() >= 0.01  # t_end is the first time it holds


def test_save_and_load_round_trip(tmp_path):
    r = simulate(make(sim={"dt": 1e-4, "t_max": 0.02}))
    r.save(tmp_path / "run")
    assert sorted(p.name for p in (tmp_path / "run").iterdir()) == [
        ".swarmfield",
        "result.npz",
        "scenario.yaml",
        "summary.json",
    ]
    with np.load(tmp_path / "run" / "result.npz", allow_pickle=False) as data:
        assert data["X"].shape == r.X.shape
    back = Result.load(tmp_path / "run")
    for name in Result.ARRAYS:
        np.testing.assert_array_equal(getattr(back, name), getattr(r, name))
    assert back.summary() == r.summary()
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    for key in (
        "status",
        "reached",
        "t_end",
        "steps",
        "dt",
        "planner",
        "controller",
        "leader_final_deviation",
        "max_final_deviation",
        "min_obstacle_clearance",
        "min_uav_distance",
        "collisions",
        "path_length",
        "reformation_time",
        "wall_time_s",
    ):
        assert key in summary


def test_a_failed_write_leaves_nothing_behind(tmp_path, monkeypatch):
    r = simulate(make(sim={"dt": 1e-4, "t_max": 0.01}))

    def broken(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(np, "savez", broken)
    with pytest.raises(OutputError, match="run: cannot write \\(disk full\\)"):
        r.save(tmp_path / "run")
    assert list(tmp_path.iterdir()) == []


def test_planner_can_be_switched_and_apf_stalls_behind_the_obstacle():
    """Classical APF on 4.1: the leader flies straight at the obstacle and stops in front of it
    (the equilibrium of Fig. 3 case 1); AAPF's consensus coupling pulls it round."""
    sc = scenario_from_dict(apply_overrides(PAPER_41, ["planner.name=apf", "sim.t_max=0.5"]))
    r = simulate(sc)
    assert r.status is Status.STALLED and "UAVs 1 at (" in r.message
    leader = r.X[-1, 0]
    assert 21.5 < leader[0] < 24.5 and abs(leader[1] - 11.0) < 1e-9


def test_guard_never_lets_a_fast_uav_through_a_thin_wall(rng):
    """Steps far longer than the wall is thick: the swept path is checked, not its end."""
    from swarmfield.engine.loop import guard_steps
    from swarmfield.model.geometry import Boxes, World

    world = World([Boxes(np.array([[4.9, -50.0]]), np.array([5.1, 50.0]))], dim=2)
    X = np.column_stack([rng.uniform(0, 4.5, 200), rng.uniform(-5, 5, 200)])
    dX = np.column_stack([rng.uniform(1, 50, 200), rng.uniform(-3, 3, 200)])
    clearance = world.signed_distance(X).min(axis=1)
    safe = guard_steps(world, X, dX, clearance, level=0.05)
    end = X + safe
    assert (end[:, 0] < 4.9).all()  # still on the near side
    assert world.signed_distance(end).min() >= 0.05 - 1e-8
    # The step keeps its direction and is shortened only as far as needed (within 1 %).
    np.testing.assert_allclose(safe[:, 0] * dX[:, 1] - safe[:, 1] * dX[:, 0], 0.0, atol=1e-9)
    np.testing.assert_allclose(end[:, 0], np.minimum(X[:, 0] + dX[:, 0], 4.85), rtol=0.01)


def test_guard_leaves_steps_clear_of_obstacles_unchanged(rng):
    from swarmfield.engine.loop import guard_steps
    from swarmfield.model.geometry import Circles, World

    world = World([Circles(np.zeros((1, 2)), np.array([1.0]))], dim=2)
    X = np.array([[5.0, 0.0], [0.0, 3.0]])
    dX = np.array([[1.0, 0.0], [0.0, 0.5]])
    clearance = world.signed_distance(X).min(axis=1)
    np.testing.assert_array_equal(guard_steps(world, X, dX, clearance, 0.1), dX)


def test_progress_is_reported_about_200_times_over_t_max():
    calls: list[float] = []
    r = simulate(make(sim={"dt": 1e-4, "t_max": 0.05}), progress=calls.append)
    assert r.status is Status.TIMEOUT
    assert len(calls) == 200 and calls == sorted(calls)
    assert calls[-1] == pytest.approx(0.05)


def _thin_wall(**sim):
    data = single_uav([0.0, 0.0], [10.0, 0.0], k_att0=3.0, k_rep=0.0)
    data["uavs"]["gamma"] = 100.0  # 3 units per step at dt = 1e-3: far more than the wall
    data["planner"]["controller"] = {"s": "sign", "phi": "linear"}
    data["obstacles"] = [{"box": {"min": [5.0, -5.0], "max": [5.001, 5.0]}}]
    data["sim"].update(dt=1e-3, t_max=1.0, **sim)
    return scenario_from_dict(data)


def test_a_step_that_tunnels_through_a_thin_wall_is_a_collision():
    r = simulate(_thin_wall())
    assert r.status is Status.COLLISION and "passed through an obstacle" in r.message
    assert r.collisions == 1 and r.min_obstacle_clearance <= 0
    # No recorded position is inside the wall: only the segment test can see this.
    assert (r.scenario.world.signed_distance(r.X.reshape(-1, 2)) > 0).all()


def test_a_tunnel_is_counted_once_when_collisions_are_recorded():
    r = simulate(_thin_wall(collision="record"))
    assert r.collisions == 1 and r.status is not Status.COLLISION


def test_the_clearance_guard_stops_in_front_of_the_thin_wall():
    r = simulate(_thin_wall(min_clearance=0.05))
    assert r.collisions == 0 and r.min_obstacle_clearance > 0.04
    assert r.X[-1, 0, 0] < 5.0


@pytest.mark.parametrize("engine", ["numpy", "compiled"])
def test_the_recorded_velocity_is_the_one_flown_when_the_guard_shortens_a_step(engine):
    """A UAV with no repulsion driven at a wall, held off it only by the step guard: the
    frames record the guard's stop, not the 4 m/s still commanded."""
    if engine == "compiled":
        pytest.importorskip("numba")
    sc = scenario_from_dict(
        {
            "sim": {"dt": 0.01, "t_max": 4, "tol": 0.05, "min_clearance": 0.1, "engine": engine},
            "uavs": {"start": [[0.0, 0.0]], "radius": 0.2, "v_max": 4.0},
            "formation": {"goal": [10.0, 0.0]},
            "obstacles": [{"box": {"min": [5.0, -5.0], "max": [6.0, 5.0]}}],
            "planner": {"name": "apf", "k_att0": 5, "k_rep": 0,
                        "controller": {"s": "sat", "phi": "linear"}},
        }
    )  # fmt: skip
    r = simulate(sc)
    assert r.engine == engine and r.collisions == 0
    flown = np.linalg.norm(np.diff(r.X[:, 0], axis=0), axis=1) / np.diff(r.t)
    np.testing.assert_allclose(np.linalg.norm(r.u[:-1, 0], axis=1), flown, atol=1e-9)
    assert np.linalg.norm(r.u[-2, 0]) < 1e-6  # standing at the guard's floor


def test_a_short_run_getting_under_way_is_not_taken_as_stalled():
    """A forest world cut to 0.5 s: its UAVs accelerate from rest at ``a_max`` and cover less
    than the stall's share of their way; the default window waits for them to get under way
    (before, a quarter of ``t_max`` stopped the run as ``stalled`` at 0.12 s). A set window
    still stalls it."""
    from swarmfield.engine.loop import stall_window
    from swarmfield.studies.worlds import generate

    data = generate("forest", 0, 0)
    data["sim"]["t_max"] = 0.5
    data["sim"]["engine"] = "numpy"
    sc = scenario_from_dict(data)
    v, a = float(sc.limit("v_max").min()), float(sc.limit("a_max").min())
    assert stall_window(sc) * sc.sim.dt >= v / a > sc.sim.t_max / 4
    assert simulate(sc).status == "timeout"
    data["sim"]["stall"] = {"window": 0.1}
    assert simulate(scenario_from_dict(data)).status == "stalled"


def test_a_run_folder_keeps_each_obstacle_as_written_without_its_null_shapes(tmp_path):
    """Each obstacle is written with its one shape (and its motion), not the other shapes'
    nulls, so a folder of a large world stays within the size a folder is read; the scenario
    read back is the one flown."""
    from swarmfield.io.yamlio import read_yaml

    obstacles = [{"circle": {"center": [25, 11], "radius": 0.5}},
                 {"box": {"min": [30, 2], "max": [31, 3]},
                  "motion": {"velocity": [0.0, 1.0]}}]  # fmt: skip
    r = simulate(make(obstacles=obstacles, sim={"dt": 1e-4, "t_max": 0.01}))
    r.save(tmp_path / "run")
    written = read_yaml(tmp_path / "run" / "scenario.yaml")["obstacles"]
    assert [sorted(o) for o in written] == [["circle"], ["box", "motion"]]
    assert Result.load(tmp_path / "run").scenario == r.scenario
