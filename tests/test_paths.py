"""Shortest obstacle-free paths (the yardstick of path_ratio) against hand-computed detours."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import make
from swarmfield.engine.simulate import simulate
from swarmfield.model.geometry import Boxes, Circles, Polygon, World
from swarmfield.model.routes import shortest_paths
from swarmfield.results.metrics import path_ratios


def box_world() -> World:
    return World([Boxes(np.array([[-1.0, -1.0]]), np.array([[1.0, 1.0]]))], dim=2)


@pytest.mark.parametrize("margin", [1e-9, 0.05, 0.2])
def test_detour_round_one_box(margin):
    """From (-3, 0) to (3, 0) past the square [-1, 1]^2 grown by m: up to the corner
    (-1 - m, 1 + m), along the top, down from (1 + m, 1 + m)."""
    m = margin
    want = 2 * np.hypot(2 - m, 1 + m) + 2 + 2 * m
    got = shortest_paths(box_world(), np.array([[-3.0, 0]]), np.array([[3.0, 0]]), margin=m)
    assert got[0] == pytest.approx(want, rel=1e-9)


def test_clear_line_is_the_straight_distance():
    got = shortest_paths(box_world(), np.array([[-3.0, 2.0]]), np.array([[3.0, 3.0]]))
    assert got[0] == pytest.approx(np.hypot(6, 1))


def test_detour_round_a_circle_within_half_a_percent():
    """Tangent lines and the arc between them: 2 sqrt(d^2 - R^2) + R (pi - 2 acos(R / d)) for
    end points at distance d on either side of a circle of radius R (grown by the margin)."""
    R, d, m = 1.0, 4.0, 0.05
    world = World([Circles(np.zeros((1, 2)), np.array([R]))], dim=2)
    got = shortest_paths(world, np.array([[-d, 0.0]]), np.array([[d, 0.0]]), margin=m)[0]
    r = R + m
    exact = 2 * np.sqrt(d * d - r * r) + r * (np.pi - 2 * np.arccos(r / d))
    assert exact <= got <= exact * 1.005


def test_u_shaped_polygon_is_walked_round_not_through():
    """A U open to the left; from inside it to a point behind its back wall the path leaves
    through the opening and goes round an arm: far longer than the straight line."""
    u = Polygon(np.array([[0, 0], [4, 0], [4, 4], [0, 4], [0, 3], [3, 3], [3, 1], [0, 1.0]]))
    world = World([u], dim=2)
    start, end = np.array([[2.0, 2.0]]), np.array([[6.0, 2.0]])
    got = shortest_paths(world, start, end, margin=1e-9)[0]
    # (2, 2) -> (0, 1) -> (0, 0) -> (4, 0) -> (6, 2)
    want = np.hypot(2, 1) + 1 + 4 + np.hypot(2, 2)
    assert got == pytest.approx(want, rel=1e-6)


def test_end_point_near_a_wall_still_gets_a_path():
    """An end point closer to a wall than the margin: the margin shrinks, the path exists."""
    got = shortest_paths(box_world(), np.array([[-1.01, 0.0]]), np.array([[3.0, 0.0]]), 0.05)
    assert np.isfinite(got[0]) and got[0] > 4.0


def test_path_ratio_of_a_run_and_its_3d_reason():
    r = simulate(make())
    ratios, note = path_ratios(r)
    assert note is None and len(ratios) == 5
    assert all(1.0 <= x < 1.2 for x in ratios)  # 4.1: one small circle, a short detour
    f = r.scenario.formation_model
    shortest = shortest_paths(r.scenario.world, r.scenario.start, f.goal - f.offsets)
    np.testing.assert_allclose(ratios, r.path_length / shortest)
    assert r.summary()["path_ratio"] == ratios


def test_path_ratio_in_3d_and_none_without_reaching_the_goal():
    """In 3D the yardstick is the grid route (`grid_route`): a ratio of at least 1 for every
    UAV of the shipped 3D example; a run that does not arrive has none, with the reason."""
    from swarmfield.model.scenario import load_scenario
    from swarmfield.studies.reproduce import scenario_path

    r3 = simulate(load_scenario(scenario_path("example-3d.yaml")))
    ratios, note = path_ratios(r3)
    assert r3.reached and note is None and len(ratios) == r3.scenario.n
    assert all(1.0 <= x < 1.5 for x in ratios)
    short = simulate(make(sim={"dt": 1e-4, "t_max": 0.05, "tol": 0.01}))
    assert not short.reached and short.summary()["path_ratio"] is None
    assert "not reached" in short.summary()["path_ratio_note"]


def full_graph_paths(world: World, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """The reference: every pair of convex corners (and every end point to every corner)
    tested for sight, one segment at a time, and Dijkstra by scipy on the full graph."""
    import shapely
    from scipy.sparse import lil_array
    from scipy.sparse.csgraph import dijkstra
    from shapely.ops import unary_union

    from swarmfield.model.routes import _GRAZE, PATH_MARGIN, _convex_corners

    margin = min(PATH_MARGIN, 0.5 * world.clearance(np.vstack([starts, ends])).min())
    merged = unary_union([o for s in world.shapes for o in s.outlines(margin)])
    core = merged.buffer(-_GRAZE)
    corners = _convex_corners(merged)[0]
    out = []
    for start, end in zip(starts, ends, strict=True):
        nodes = np.vstack([corners, start, end])
        graph = lil_array((len(nodes), len(nodes)))
        for a in range(len(nodes)):
            for b in range(a + 1, len(nodes)):
                if not core.intersects(shapely.LineString([nodes[a], nodes[b]])):
                    graph[a, b] = graph[b, a] = np.linalg.norm(nodes[a] - nodes[b])
        out.append(dijkstra(graph.tocsr(), indices=len(nodes) - 2)[len(nodes) - 1])
    return np.array(out)


@pytest.mark.parametrize(("family", "index"), [("traps", 3), ("traps", 7), ("forest", 0)])
def test_tangent_edges_give_the_full_visibility_graph_paths(family, index):
    """Only edges tangent at their corners are tested for sight (the reduced visibility
    graph); the lengths equal those of the full graph, built one segment at a time."""
    from swarmfield.model.scenario import scenario_from_dict
    from swarmfield.studies.worlds import generate

    sc = scenario_from_dict(generate(family, 0, index, {"uavs": 2}))
    f = sc.formation_model
    ends = f.goal - f.offsets
    got = shortest_paths(sc.static_world, sc.start, ends)
    np.testing.assert_allclose(got, full_graph_paths(sc.static_world, sc.start, ends), rtol=1e-12)
    assert np.all(np.isfinite(got)) and np.all(got >= np.linalg.norm(ends - sc.start, axis=1))
