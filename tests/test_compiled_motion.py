"""Moving obstacles in the compiled engine: placed as
[`World.at`][swarmfield.model.geometry.World.at] places them, and runs among them equal to the numpy
specification's."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from conftest import SCENARIOS
from swarmfield.engine.compiled.motion import TIMES, kernel_order, motion_arrays, place
from swarmfield.engine.compiled.shapes import BOX, CIRC, EDGE, GRID_ON, GRIDF, obstacle_arrays
from swarmfield.io.yamlio import read_yaml
from swarmfield.model.geometry import Boxes, Circles, Polygon
from swarmfield.model.scenario import scenario_from_dict
from swarmfield.studies.worlds import generate

pytest.importorskip("numba", reason="the compiled engine needs numba (extra 'fast')")

from test_compiled_escape import assert_same_escape_run

#: Out of kind order (a box, a polygon, then circles): a box on waypoints, a U-shaped
#: polygon drifting at a constant velocity across the goal's way, a circle holding its only
#: waypoint and a still circle.
MIXED = [
    {
        "box": {"min": [8, -3], "max": [9, 3]},
        "motion": {"waypoints": [[0.5, 8.5, 0], [2.0, 8.5, 2.5], [4.0, 9, -3]]},
    },
    {
        "polygon": {
            "vertices": [[18, -3], [22, -3], [22, 3], [18, 3], [18, 2], [21, 2], [21, -2], [18, -2]]
        },
        "motion": {"velocity": [0.3, 0.1]},
    },
    {"circle": {"center": [25, -4], "radius": 1.0}, "motion": {"waypoints": [[1.0, 25, -4]]}},
    {"circle": {"center": [12, 5], "radius": 0.8}},
]


def mixed(planner: str, **sim) -> dict:
    data = read_yaml(SCENARIOS / "example-moving.yaml")
    data["obstacles"] = copy.deepcopy(MIXED)
    data["planner"]["name"] = planner
    data["sim"].update({"t_max": 12.0, **sim})
    return data


def moving_3d() -> dict:
    data = read_yaml(SCENARIOS / "example-3d.yaml")
    data["obstacles"][0]["motion"] = {"velocity": [0.0, 0.5, 0.2]}
    start = data["obstacles"][1]["sphere"]["center"]
    data["obstacles"][1]["motion"] = {"waypoints": [[0.0, *start], [4.0, 8.0, -2.0, 3.0]]}
    data["obstacles"].append(
        {"box": {"min": [9, 3, 0], "max": [10, 4, 6]}, "motion": {"velocity": [0, -1.0, 0]}}
    )
    return data


def kernel_reference(world):
    """The obstacle tuple's circles, box rows and edge rows computed from a still world's
    shapes (in the kernel's order)."""
    circles = [world.shapes[k] for k in world.kind_order if isinstance(world.shapes[k], Circles)]
    boxes = [world.shapes[k] for k in world.kind_order if isinstance(world.shapes[k], Boxes)]
    polygons = [world.shapes[k] for k in world.kind_order if isinstance(world.shapes[k], Polygon)]
    d = world.dim
    stack = lambda parts, empty: np.vstack(parts) if parts else empty  # noqa: E731
    lows = stack([b.lows for b in boxes], np.zeros((0, d)))
    highs = stack([b.highs for b in boxes], np.zeros((0, d)))
    edges = [
        stack([getattr(p, k) for p in polygons], np.zeros((0, d))) for k in ("_a", "_b", "_ab")
    ]
    return (
        stack([c.centers for c in circles], np.zeros((0, d))),
        np.stack([(lows + highs) / 2, (highs - lows) / 2, lows, highs]),
        edges,
        np.concatenate([p._ab2 for p in polygons]) if polygons else np.zeros(0),
    )


@pytest.mark.parametrize("data", [mixed("aapf"), moving_3d()], ids=["2d-mixed", "3d"])
def test_obstacles_are_placed_where_world_at_places_them(data):
    """At every step, before, between and after the waypoints: the same numbers to the bit."""
    sc = scenario_from_dict({**data, "sim": {**data["sim"], "t_max": 6.0}})
    obs = obstacle_arrays(sc)
    assert obs[GRIDF][GRID_ON] == 0.0  # the grid bins obstacles where they are at t = 0
    mo = motion_arrays(sc, obs, round(sc.sim.t_max / sc.sim.dt))
    # every step's time and the one after the last (where the safety filter's obstacle
    # velocity over the last step ends)
    assert mo[TIMES].shape[0] == round(sc.sim.t_max / sc.sim.dt) + 2
    d = sc.dim
    for k in range(0, mo[TIMES].shape[0], 7):
        place(obs, mo, k)
        circles, boxes, edges, ab2 = kernel_reference(sc.world.at(mo[TIMES][k]))
        np.testing.assert_array_equal(obs[CIRC][:, :d], circles)
        np.testing.assert_array_equal(obs[BOX], boxes)
        for row, want in enumerate(edges):
            np.testing.assert_array_equal(obs[EDGE][row], want)
        np.testing.assert_array_equal(obs[EDGE][3][:, 0], ab2)


def test_the_kernel_order_is_circles_boxes_polygons():
    sc = scenario_from_dict(mixed("aapf"))
    assert sc.world.kind_order == [2, 0, 1]  # circles (one shape of two), box, polygon
    np.testing.assert_array_equal(kernel_order(sc.world), [2, 3, 0, 1])


@pytest.mark.parametrize("guard", [False, True], ids=["free", "guarded"])
@pytest.mark.parametrize("planner", ["apf", "aapf", "sa-apf", "dsa-aapf"])
def test_runs_among_moving_obstacles_equal_the_numpy_runs(planner, guard):
    """Every kind moving (or not) in a world listed out of kind order; the guard and the
    exact segment test measure against the obstacles where the step ends."""
    sim = {"min_clearance": 0.1, "max_step": 0.05} if guard else {}
    fast = assert_same_escape_run(scenario_from_dict(mixed(planner, **sim)))
    assert fast.engine == "compiled"


@pytest.mark.parametrize("index", range(3))
@pytest.mark.parametrize("planner", ["sa-apf", "dsa-aapf"])
def test_generated_moving_worlds_run_the_same(planner, index):
    """The family's moving worlds, whole runs, without the safety filter, whose 1-ulp
    differences grow past 1e-9 over a run this long (its own tests: test_compiled_safety)."""
    data = generate("moving", 0, index)
    data["planner"]["name"] = planner
    data["planner"]["safety"] = None
    assert_same_escape_run(scenario_from_dict(data))


@pytest.mark.parametrize("planner", ["aapf", "dsa-aapf"])
def test_moving_spheres_and_boxes_in_3d_run_the_same(planner):
    data = moving_3d()
    data["planner"]["name"] = planner
    assert_same_escape_run(scenario_from_dict(data))
