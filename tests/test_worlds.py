"""World families: valid, seeded, and what each family's parameters say."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from typer.testing import CliRunner

from swarmfield.cli import app
from swarmfield.errors import ScenarioError
from swarmfield.model.scenario import load_scenario, scenario_from_dict
from swarmfield.studies.traps import trap_world
from swarmfield.studies.worlds import BODY, FAMILIES, FREE_RADIUS, formation, generate


@pytest.mark.parametrize("family", list(FAMILIES))
def test_every_family_is_valid_seeded_and_varied(family):
    a, b = generate(family, 3, 0), generate(family, 3, 0)
    assert a == b
    assert generate(family, 3, 1)["obstacles"] != a["obstacles"]
    assert generate(family, 4, 0)["obstacles"] != a["obstacles"]
    sc = scenario_from_dict(a)
    assert sc.world.n_obstacles > 0 and sc.dim == (3 if family == "forest3d" else 2)


@pytest.mark.parametrize("family", [f for f in FAMILIES if f != "traps"])
@pytest.mark.parametrize("shape", ["line", "v", "grid", "ring"])
def test_starts_and_slots_are_clear_of_every_obstacle(family, shape):
    for index in range(3):
        sc = scenario_from_dict(generate(family, 0, index, {"uavs": 12, "shape": shape}))
        f = sc.formation_model
        points = np.vstack([sc.start, f.goal - f.offsets])
        assert sc.world.clearance(points).min() > FREE_RADIUS + BODY["radius"] - 1e-9


@pytest.mark.parametrize("shape", ["line", "v", "grid", "ring"])
@pytest.mark.parametrize("n", [1, 2, 5, 9, 30])
def test_formations_have_the_spacing_asked_and_a_connected_tree(shape, n):
    offsets, edges = formation(shape, n, 2.0)
    assert offsets.shape == (n, 2) and not offsets[0].any()
    assert len(edges) == n - 1  # a tree: each UAV linked to one before it
    assert all(0 < i < j <= n for i, j in edges)
    if n > 1:
        gaps = np.linalg.norm(offsets[:, None] - offsets[None], axis=-1)
        np.fill_diagonal(gaps, np.inf)
        nearest = gaps.min(axis=1)
        if shape == "ring":  # the followers on a circle of at least one spacing about the leader
            radius = np.linalg.norm(offsets[1:], axis=1)
            np.testing.assert_allclose(radius, radius[0])
            assert radius[0] >= 2.0 - 1e-9
        else:
            np.testing.assert_allclose(nearest, 2.0)
    d3, _ = formation(shape, n, 2.0, d=3)
    np.testing.assert_array_equal(d3[:, :2], offsets)
    assert not d3[:, 2].any()


def test_forest_density_sets_the_obstacle_count():
    for density, count in ((0.5, 4), (2.0, 16)):
        data = generate("forest", 0, 0, {"density": density})
        assert len(data["obstacles"]) == count  # 40 m x 20 m = 8 hundred square metres
    data = generate("forest3d", 0, 0, {"density": 1.0, "height": 10})
    assert len(data["obstacles"]) == 8  # 40 x 20 x 10 m = 8 thousand cubic metres
    assert all("sphere" in o for o in data["obstacles"])


def test_corridor_walls_leave_exactly_one_gap_each():
    data = generate("corridor", 0, 2, {"walls": 3, "gap": 4.0, "thickness": 0.5})
    boxes = [o["box"] for o in data["obstacles"]]
    assert len(boxes) == 6
    for low, high in zip(boxes[::2], boxes[1::2], strict=True):
        assert low["min"][0] == high["min"][0] and low["max"][0] - low["min"][0] == 0.5
        assert high["min"][1] - low["max"][1] == pytest.approx(4.0)


def test_polygons_are_convex_or_concave_as_asked():
    def convex(o):
        p = shapely.Polygon(o["polygon"]["vertices"])
        return p.is_valid and p.convex_hull.area == pytest.approx(p.area)

    convexes = generate("polygons", 0, 0, {"concave": 0.0, "count": 6})["obstacles"]
    assert len(convexes) == 6 and all(convex(o) for o in convexes)
    stars = generate("polygons", 0, 0, {"concave": 1.0, "count": 6})["obstacles"]
    assert all(shapely.Polygon(o["polygon"]["vertices"]).is_valid for o in stars)
    assert not any(convex(o) for o in stars)


def test_moving_obstacles_cross_the_path_about_when_the_formation_passes():
    sc = scenario_from_dict(generate("moving", 0, 0, {"count": 2, "speed": 3.0}))
    cruise = 0.8 * BODY["v_max"]
    for k in range(2):
        x = 40 * (k + 1) / 3
        meet = x / cruise
        centre = sc.world.at(meet).shapes[0].spheres()[0][k]
        assert centre[0] == pytest.approx(x)
        assert abs(centre[1] - 10) <= 0.2 * 3.0 * meet + 1e-9  # within the drawn timing


def test_traps_family_is_the_trap_generator():
    assert generate("traps", 5, 7, {"uavs": 3}) == trap_world(5, 7, 3)[1]


@pytest.mark.parametrize(
    ("family", "params", "message"),
    [
        ("forest", {"density": -1}, "family.density: Input should be greater than or equal"),
        ("forest", {"bogus": 1}, "family: unknown key 'bogus'; expected one of"),
        ("forest", {"uavs": 101}, "family.uavs"),
        ("traps", {"uavs": 6}, "family.uavs"),
        ("nowhere", {}, "family: unknown 'nowhere'"),
        ("forest", {"density": 1, "radius": [30, 31]}, "no room for obstacle 1 "),
    ],
)
def test_bad_parameters_are_one_line_naming_the_key(family, params, message):
    with pytest.raises(ScenarioError, match=message):
        generate(family, 0, 0, params)


def test_bench_world_writes_a_family_world(tmp_path):
    runner = CliRunner()
    out = tmp_path / "forest.yaml"
    args = ["bench", "world", "2", "5", "--family", "forest", "--param", "density=2"]
    res = runner.invoke(app, [*args, "--uavs", "7", "--out", str(out)])
    assert res.exit_code == 0, res.output
    sc = load_scenario(out)
    dumped = sc.model_dump(mode="json", exclude_none=True)["obstacles"]
    assert sc.n == 7 and dumped == generate("forest", 2, 5, {"density": 2, "uavs": 7})["obstacles"]
    res = runner.invoke(app, ["bench", "world", "0", "0", "--param", "density"])
    assert res.exit_code == 2 and "--param 'density': expected key=value" in res.output
    res = runner.invoke(app, [*args[:6], "--param", "density=-2", "--out", str(out), "--force"])
    assert res.exit_code == 2 and "family.density" in res.output
