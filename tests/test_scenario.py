"""Scenario validation: every bad input is one line naming the field and the problem."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from conftest import DATA, PAPER_41
from swarmfield.errors import ScenarioError
from swarmfield.method.control import Controller
from swarmfield.model.scenario import apply_overrides, load_scenario, scenario_from_dict


def test_the_issue_example_means_what_the_paper_means():
    sc = load_scenario(DATA / "issue-example.yaml")
    assert (sc.n, sc.dim) == (5, 2)
    np.testing.assert_array_equal(sc.start[0], [1, 11])
    np.testing.assert_array_equal(sc.gamma, [1, 3, 5, 3, 3])
    f = sc.formation_model
    np.testing.assert_array_equal(f.goal, [50, 11])
    a = f.adjacency.toarray()
    assert a[0, 1] == a[0, 3] == a[0, 4] == a[1, 2] == a[2, 3] == a[3, 4] == 1
    assert a.sum() == 12
    # Eq. 2: follower 2's target trails the leader by D_2 = (1, -1).
    np.testing.assert_array_equal(f.targets(sc.start)[1], [0, 12])
    np.testing.assert_array_equal(sc.per_uav("h"), [13, 1.7, 1.7, 1.7, 1.7])
    assert Controller.of(sc.planner.controller).label == "sat/fixed-time"
    assert sc.world.n_obstacles == 1


def bad(path: str, value) -> str:
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(apply_overrides(PAPER_41, [f"{path}={value}"]))
    message = str(info.value)
    assert "\n" not in message
    return message


@pytest.mark.parametrize(
    ("path", "value", "expected"),
    [
        ("planner.k_atr", "3", "planner: unknown key 'k_atr' (did you mean 'k_att0'?)"),
        ("sim.tmax", "3", "sim: unknown key 'tmax' (did you mean 't_max'?)"),
        ("obstacle", "[]", "scenario: unknown key 'obstacle' (did you mean 'obstacles'?)"),
        ("uavs.gamma", "[1, 3, 5, 3]", "uavs.gamma: has 4 values but there are 5 UAVs"),
        ("planner.tau", "[1, 2]", "planner.tau: has 2 values but there are 5 UAVs"),
        ("formation.offsets", "[[0, 0], [1, 1]]", "formation.offsets: has 2 entries"),
        ("sim.dt", ".nan", "sim.dt: Input should be a finite number"),
        ("planner.k_rep", ".inf", "planner.k_rep: Input should be a finite number"),
        ("uavs.start.2", "[1, .nan]", "uavs.start[2][1]: Input should be a finite number"),
        (
            "obstacles.0.circle.radius",
            "-0.5",
            "obstacles[0].circle.radius: Input should be greater",
        ),
        ("sim.dt", "0", "sim.dt: Input should be greater than 0"),
        (
            "obstacles",
            "[{polygon: {vertices: [[0, 0], [2, 2], [2, 0], [0, 2]]}}]",
            "obstacles[0].polygon: not a simple polygon (Self-intersection",
        ),
        (
            "uavs.start.0",
            "[25, 11.2]",
            "uavs.start[0] (UAV 1): [25.0, 11.2] is inside obstacles[0]",
        ),
        ("formation.goal", "[25, 11]", "formation.goal: [25.0, 11.0] is inside obstacles[0]"),
        (
            "formation.offsets.1",
            "[25, 0]",
            "formation.offsets[1]: UAV 2's final slot X_g1 - D_2: [25.0, 11.0] is inside",
        ),
        (
            "formation.edges",
            "[[1, 2], [3, 4], [4, 5]]",
            "formation.edges: the communication graph is disconnected",
        ),
        ("formation.edges.0", "[1, 1]", "formation.edges[0]: a UAV cannot link to itself"),
        (
            "formation.edges.0",
            "[1, 9]",
            "formation.edges[0]: UAV numbers are 1-based and at most 5",
        ),
        ("formation.edges.1", "[2, 1]", "formation.edges[1]: duplicate link [2, 1]"),
        (
            "formation.goal",
            "[50, 11, 2]",
            "formation.goal: has 3 coordinates but the scenario is 2D",
        ),
        ("uavs.start.3", "[1, 21, 0]", "uavs.start[3]: has 3 coordinates but the scenario is 2D"),
        ("obstacles.0.circle.center", "[25, 11, 0]", "obstacles[0].center: has 3 coordinates"),
        (
            "formation.offsets.0",
            "[1, 0]",
            "formation.offsets[0]: the leader's offset D_1 must be zero",
        ),
        ("planner.name", "apff", "planner: unknown planner 'apff' (did you mean 'apf'?)"),
        ("planner.controller.phi", "fast", "planner.controller.phi: Input should be 'linear'"),
        ("sim.collision", "ignore", "sim.collision: Input should be 'stop' or 'record'"),
        ("obstacles.0", "{}", "obstacles[0]: give exactly one shape"),
        ("uavs.start.1", "[1]", "uavs.start[1]: List should have at least 2 items"),
        ("planner.alpha", "1.0", "planner.alpha: Input should be less than 1"),
        ("sim.record_every", "0", "sim.record_every: Input should be greater than or equal to 1"),
    ],
)
def test_bad_input_is_one_line_naming_the_field(path, value, expected):
    assert expected in bad(path, value)


def test_polygon_in_a_3d_scenario_is_rejected():
    data = copy.deepcopy(PAPER_41)
    data["uavs"]["start"] = [[*p, 0] for p in data["uavs"]["start"]]
    data["formation"]["goal"] = [50, 11, 0]
    data["formation"]["offsets"] = [[*p, 0] for p in data["formation"]["offsets"]]
    data["obstacles"] = [{"polygon": {"vertices": [[20, 0], [22, 0], [22, 2]]}}]
    with pytest.raises(ScenarioError, match=r"obstacles\[0\]\.polygon: polygons are 2D only"):
        scenario_from_dict(data)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("sim: [1, 2\n", "line 2"),
        ("- 1\n- 2\n", "expected a mapping of sections, got list"),
        ("", "expected a mapping of sections, got NoneType"),
    ],
)
def test_malformed_files(tmp_path, text, expected):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ScenarioError, match=expected):
        load_scenario(path)


def test_missing_file(tmp_path):
    with pytest.raises(ScenarioError, match="cannot read"):
        load_scenario(tmp_path / "nope.yaml")


def test_yaml_tags_are_not_executed(tmp_path):
    path = tmp_path / "evil.yaml"
    path.write_text("name: !!python/object/apply:os.system ['echo hacked']\n")
    with pytest.raises(ScenarioError):
        load_scenario(path)


@pytest.mark.parametrize(
    ("override", "expected"),
    [
        ("sim.dt", "expected key.path=value"),
        ("=3", "expected key.path=value"),
        ("uavs.start.9=[1, 2]", "uavs.start.9 is not an index of the list"),
        ("sim.dt.x=1", "sim.dt is a value, not a section"),
        ("sim.dt=[1, 2", "--set sim.dt: line 1: (did not find )?expected ',' or ']'"),
    ],
)
def test_bad_overrides(override, expected):
    with pytest.raises(ScenarioError, match=expected.replace(".", r"\.").replace("[", r"\[")):
        apply_overrides(PAPER_41, [override])


def test_overrides_are_typed_yaml_and_validated():
    data = apply_overrides(
        PAPER_41, ["sim.dt=2.0e-4", "uavs.gamma=[1, 1, 1, 1, 1]", "planner.controller.s=sign"]
    )
    sc = scenario_from_dict(data)
    assert sc.sim.dt == 2e-4
    np.testing.assert_array_equal(sc.gamma, 1.0)
    assert sc.planner.controller.s == "sign"
    assert PAPER_41["sim"]["dt"] == 1e-4  # the input is not modified


def test_scalar_per_uav_values_broadcast():
    sc = scenario_from_dict(apply_overrides(PAPER_41, ["uavs.gamma=2", "planner.h=3"]))
    np.testing.assert_array_equal(sc.gamma, [2] * 5)
    np.testing.assert_array_equal(sc.per_uav("h"), [3] * 5)


def test_consecutive_circles_share_one_shape_and_keep_scenario_numbering():
    data = copy.deepcopy(PAPER_41)
    data["obstacles"] = [
        {"circle": {"center": [10, 0], "radius": 1}},
        {"circle": {"center": [20, 0], "radius": 1}},
        {"polygon": {"vertices": [[30, -1], [32, -1], [32, 1]]}},
        {"circle": {"center": [40, 0], "radius": 1}},
    ]
    world = scenario_from_dict(data).world
    assert [s.count for s in world.shapes] == [2, 1, 1]
    d = world.signed_distance(np.array([[40.0, 2.0]]))[0]
    assert int(np.argmin(d)) == 3
