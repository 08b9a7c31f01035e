"""Moving obstacles: the motion itself, the world at a time, validation, and a circle that
crosses the formation's path."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from conftest import SCENARIOS
from swarmfield.engine.simulate import simulate
from swarmfield.errors import ScenarioError
from swarmfield.io.yamlio import read_yaml
from swarmfield.model.motion import Motion, Track
from swarmfield.model.scenario import load_scenario, scenario_from_dict
from swarmfield.plot.figures import trajectory
from swarmfield.results.result import Status

CROSSING = read_yaml(SCENARIOS / "example-moving.yaml")


def _crossing(**planner) -> dict:
    data = copy.deepcopy(CROSSING)
    data["planner"].update(planner)
    return data


def test_velocity_and_waypoint_displacements():
    track = Track(1, np.array([1.0, 3.0]), np.array([[0.0, 0.0], [4.0, -2.0]]))
    motion = Motion(np.array([[2.0, -1.0], [0.0, 0.0]]), (track,))
    np.testing.assert_allclose(motion.displacement(0.5), [[1.0, -0.5], [0.0, 0.0]])
    np.testing.assert_allclose(motion.displacement(2.0)[1], [2.0, -1.0])  # halfway
    np.testing.assert_allclose(motion.displacement(10.0)[1], [4.0, -2.0])  # holds the last
    lo, hi = motion.extremes(2.0)
    np.testing.assert_allclose(lo, [[0.0, -2.0], [0.0, -1.0]])
    np.testing.assert_allclose(hi, [[4.0, 0.0], [2.0, 0.0]])
    # The extremes are those of the sampled displacement (motion is straight between points).
    sampled = np.array([motion.displacement(t) for t in np.linspace(0, 2.0, 401)])
    np.testing.assert_allclose(lo, sampled.min(axis=0), atol=1e-12)
    np.testing.assert_allclose(hi, sampled.max(axis=0), atol=1e-12)


def test_waypoints_place_the_reference_point_and_queries_follow_it():
    data = copy.deepcopy(CROSSING)
    data["obstacles"] = [
        {
            "box": {"min": [10, 4], "max": [12, 6]},  # centre (11, 5)
            "motion": {"waypoints": [[1.0, 20, 5], [3.0, 20, -5]]},
        }
    ]
    sc = scenario_from_dict(data)
    np.testing.assert_allclose(sc.world.shapes[0].centers, [[20, 5]])  # held before t = 1
    at2 = sc.world.at(2.0)
    np.testing.assert_allclose(at2.shapes[0].centers, [[20, 0]])
    # A query at t is the t = 0 query translated by the displacement (translation invariance).
    X = np.random.default_rng(3).uniform(0, 30, size=(50, 2))
    np.testing.assert_allclose(
        at2.signed_distance(X + np.array([0, -5])),
        sc.world.signed_distance(X),
        rtol=1e-12,
        atol=1e-12,
    )
    assert sc.world.at(2.0) is at2  # the loop asks twice per step; the second is remembered


def test_the_field_sees_the_obstacle_where_it_is_now():
    """The loop gives the planner the world at the step's time (``planner.world``); a moving
    circle at t = 3 gives the field of a still circle placed there."""
    from swarmfield.method.planners import make_planner

    moving = scenario_from_dict(CROSSING)
    t = 3.0
    static = copy.deepcopy(CROSSING)
    static["obstacles"] = [{"circle": {"center": [15, 12 - 3 * t], "radius": 1.5}}]
    X = moving.start + np.array([11, -0.5])

    def step(scenario, at):
        planner = make_planner(scenario, np.random.default_rng(0))
        planner.world = scenario.world.at(at)
        return planner.step(at, X)

    a, b = step(moving, t), step(scenario_from_dict(static), t)
    np.testing.assert_allclose(a.force, b.force, rtol=1e-12)
    np.testing.assert_array_equal(a.in_zone, b.in_zone)
    assert np.abs(a.force - step(moving, 0.0).force).max()


def _clearance_over_run(result) -> np.ndarray:
    """Each frame's smallest body clearance to the obstacle where it was then, computed again
    from the recorded positions."""
    sc = result.scenario
    return np.array(
        [
            (sc.world.at(float(t)).signed_distance(X).min(axis=1) - sc.radius).min()
            for t, X in zip(result.t, result.X, strict=True)
        ]
    )


def test_a_circle_crossing_the_path_is_avoided_with_repulsion_and_hits_without():
    r = simulate(scenario_from_dict(_crossing()))
    assert r.status is Status.GOAL_REACHED and r.collisions == 0 and r.uav_collisions == 0
    gaps = _clearance_over_run(r)
    assert gaps.min() > 0
    assert gaps.min() < 1.5  # it did come close: the crossing is real, not a miss by design
    # The same obstacle standing still where it starts never comes near the formation.
    still = _crossing()
    still["obstacles"][0].pop("motion")
    r_still = simulate(scenario_from_dict(still))
    assert r_still.status is Status.GOAL_REACHED
    assert r_still.min_obstacle_clearance > 5
    # A weak repulsion lets the falling circle hit the leader; the run says when and who.
    weak = simulate(scenario_from_dict(_crossing(name="apf", k_rep=5, separation=None)))
    assert weak.status is Status.COLLISION and "UAV 1 entered an obstacle" in weak.message
    hit = weak.scenario.world.at(weak.t_end).signed_distance(weak.X[-1]).min(axis=1)
    assert hit[0] <= weak.scenario.radius[0]
    assert (_clearance_over_run(weak)[:-1] > 0).all()  # touching first at the last frame


def test_guarded_steps_use_the_obstacle_at_the_end_of_the_step():
    """A UAV without repulsion flies at a wall that comes toward it. Every step keeps the
    guard's level from the wall where the wall is when the step ends (or, once the wall is
    closer than that, comes no closer), until the wall reaches the body."""
    data = {
        "sim": {"dt": 0.01, "t_max": 10, "tol": 0.05, "min_clearance": 0.3},
        "uavs": {"start": [[0, 0]], "radius": 0.2, "v_max": 3},
        "formation": {"goal": [20, 0]},
        "obstacles": [{"box": {"min": [8, -3], "max": [9, 3]}, "motion": {"velocity": [-1, 0]}}],
        "planner": {"name": "apf", "k_rep": 0, "controller": {"s": "sat", "phi": "linear"}},
    }
    r = simulate(scenario_from_dict(data))
    sc = r.scenario
    level = 0.3 + 0.2
    for k in range(len(r.t) - 1):
        after = sc.world.at(float(r.t[k + 1]))
        before = after.signed_distance(r.X[k : k + 1]).min()
        end = after.signed_distance(r.X[k + 1 : k + 2]).min()
        assert end >= min(level, before) - 1e-8, k  # the guard's slack is 1e-9
    assert r.status is Status.COLLISION  # the guard stops the UAV; it cannot dodge the wall
    assert r.X[-1, 0, 0] < 6  # the UAV was held off while the wall came on


@pytest.mark.parametrize(
    ("motion", "message"),
    [
        ({"velocity": [1, 2], "waypoints": [[0, 1, 1]]}, "exactly one of velocity or waypoints"),
        ({"velocity": [1, 2, 3]}, "obstacles[0].motion.velocity: has 3 components"),
        ({"waypoints": [[0, 1]]}, "obstacles[0].motion.waypoints[0]: List should have at least 3"),
        ({"waypoints": [[0, 1, 2, 3]]}, "obstacles[0].motion.waypoints[0]: needs [t, x, y]"),
        ({"waypoints": [[-1, 1, 2]]}, "time must be 0 or later"),
        ({"waypoints": [[0, 1, 2], [0, 3, 4]]}, "waypoints[1]: times must increase"),
        ({"speed": 3}, "unknown key 'speed'"),
    ],
)
def test_bad_motion_is_one_line_naming_the_field(motion, message):
    data = copy.deepcopy(CROSSING)
    data["obstacles"][0]["motion"] = motion
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict(data)
    assert message in str(err.value) and "\n" not in str(err.value)


def test_starts_are_checked_at_t0_and_slots_against_obstacles_that_stay():
    data = copy.deepcopy(CROSSING)
    data["obstacles"] = [  # parked on the goal at t = 0, gone by the time anyone arrives
        {"circle": {"center": [30, 0], "radius": 1}, "motion": {"velocity": [0, 5]}}
    ]
    scenario_from_dict(data)
    data["obstacles"][0].pop("motion")
    with pytest.raises(ScenarioError, match=r"formation\.goal"):
        scenario_from_dict(data)
    data["obstacles"] = [
        {"circle": {"center": [0, 0], "radius": 1}, "motion": {"velocity": [0, 5]}}
    ]
    with pytest.raises(ScenarioError, match=r"uavs.start\[0\]"):
        scenario_from_dict(data)


def test_a_slot_inside_a_still_obstacle_listed_after_a_moving_one_names_it():
    data = copy.deepcopy(CROSSING)
    data["obstacles"] = [
        {"circle": {"center": [15, 12], "radius": 1}, "motion": {"velocity": [0, -3]}},
        {"circle": {"center": [30, 0], "radius": 1}},  # the goal is inside it
    ]
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict(data)
    assert "formation.goal: [30.0, 0.0] is inside obstacles[1]" in str(err.value)


def test_the_scene_extent_covers_the_obstacle_over_the_run():
    sc = load_scenario(SCENARIOS / "example-moving.yaml")
    lo, _ = sc.extent()
    assert lo[1] <= 12 - 3 * sc.sim.t_max - 1.5
    lo0, _ = sc.extent(until=0.0)
    assert lo0[1] == pytest.approx(-1.0)


def test_trajectory_draws_the_obstacle_path_and_where_it_ends():
    r = simulate(scenario_from_dict(_crossing()))
    _, h = trajectory(r)
    (track,) = h["obstacle_tracks"]
    y = track.get_ydata()
    np.testing.assert_allclose([y[0], y[-1]], [12, 12 - 3 * r.t[-1]], atol=1e-9)
    (end,) = h["obstacles_at_end"]
    centre = end.get_path().vertices[:-1].mean(axis=0)
    np.testing.assert_allclose(centre, [15, 12 - 3 * r.t_end], atol=0.05)


def test_animation_frames_draw_the_obstacle_where_it_is(tmp_path, monkeypatch):
    from matplotlib.axes import Axes
    from matplotlib.patches import PathPatch

    from swarmfield.plot.animate import animate

    r = simulate(scenario_from_dict(_crossing()))
    drawn = []
    real = Axes.add_patch

    def spy(ax, patch):  # every obstacle patch drawn (bodies are circles), with its centre
        if isinstance(patch, PathPatch):
            drawn.append(patch.get_path().vertices[:-1].mean(axis=0))
        return real(ax, patch)

    monkeypatch.setattr(Axes, "add_patch", spy)
    frames = animate(r, tmp_path / "moving.gif", fps=2, speed=r.t[-1] / 3)
    assert frames == 7
    # Each frame draws the obstacle and its zone at 12 - 3 t: distinct heights, falling.
    y = np.array(drawn)[::2, 1]
    assert len(y) == 1 + frames and np.all(np.diff(y[1:]) < 0)
    assert y[-1] == pytest.approx(12 - 3 * r.t[-1], abs=0.05)


def test_field_map_says_the_obstacles_are_at_t0_and_orca_has_no_field():
    import matplotlib.pyplot as plt
    from typer.testing import CliRunner

    from swarmfield.cli import app
    from swarmfield.plot.field import field_map

    sc = scenario_from_dict(_crossing())
    fig, _ = field_map(sc, resolution=40)
    assert "obstacles at t = 0" in fig.axes[0].get_title()
    plt.close(fig)
    res = CliRunner().invoke(
        app, ["field", str(SCENARIOS / "example-moving.yaml"), "--set", "planner.name=orca"]
    )
    assert res.exit_code == 2 and "orca has no potential field" in res.output


def test_bodies_are_drawn_to_scale_where_the_uavs_end():
    r = simulate(scenario_from_dict(_crossing()))
    _, h = trajectory(r)
    assert len(h["bodies"]) == r.scenario.n
    for body, x, rad in zip(h["bodies"], r.X[-1], r.scenario.radius, strict=True):
        np.testing.assert_allclose(body.center, x)
        assert body.radius == rad
