"""Obstacle geometry: signed distances, normals as their gradients, nearest points, contacts."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from shapely.geometry import Polygon as ShapelyPolygon

from swarmfield.model import geometry
from swarmfield.model.geometry import Boxes, Circles, Polygon, World


def fd_gradient(f, X, h=1e-6):
    """Central finite-difference gradient of a scalar-per-row function ``f``."""
    grad = np.zeros_like(X)
    for k in range(X.shape[1]):
        e = np.zeros(X.shape[1])
        e[k] = h
        grad[:, k] = (f(X + e) - f(X - e)) / (2 * h)
    return grad


@pytest.mark.parametrize("d", [2, 3])
def test_circle_distance_is_centre_distance_minus_radius(d, rng):
    c = rng.normal(size=(3, d))
    r = np.array([0.5, 1.0, 2.0])
    X = rng.normal(scale=4, size=(50, d))
    got = Circles(c, r).signed_distance(X)
    want = np.array([[np.linalg.norm(x - c[j]) - r[j] for j in range(3)] for x in X])
    np.testing.assert_allclose(got, want, rtol=1e-12)


@pytest.mark.parametrize("d", [2, 3])
def test_circle_normal_is_distance_gradient_and_nearest_point_on_surface(d, rng):
    circles = Circles(np.zeros((1, d)), np.array([1.5]))
    X = rng.normal(scale=3, size=(40, d))
    X = X[np.linalg.norm(X, axis=1) > 0.1]
    which = np.zeros(len(X), dtype=np.intp)
    n = circles.normal(X, which)
    np.testing.assert_allclose(
        n, fd_gradient(lambda P: circles.signed_distance(P)[:, 0], X), atol=1e-7
    )
    nearest = X - circles.signed_distance(X)[:, :1] * n
    np.testing.assert_allclose(np.linalg.norm(nearest, axis=1), 1.5, atol=1e-12)


SQUARE = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]])
U_SHAPE = np.array([[0, 0], [6, 0], [6, 6], [4, 6], [4, 2], [2, 2], [2, 6], [0, 6]], dtype=float)


@pytest.mark.parametrize("vertices", [SQUARE, U_SHAPE, U_SHAPE[::-1]])
def test_polygon_distance_matches_shapely_with_sign_inside(vertices, rng):
    poly = Polygon(vertices)
    ref = ShapelyPolygon(vertices)
    X = rng.uniform(-2, 8, size=(400, 2))
    got = poly.signed_distance(X)[:, 0]
    points = shapely.points(X)
    dist = shapely.distance(ref.exterior, points)
    inside = shapely.contains(ref, points)
    np.testing.assert_allclose(np.abs(got), dist, atol=1e-12)
    np.testing.assert_array_equal(got < 0, inside)


def test_polygon_distance_of_square_is_analytic():
    poly = Polygon(SQUARE)
    X = np.array([[3.0, 1.0], [1.0, 1.0], [1.0, 1.5], [3.0, 3.0], [-1.0, 1.0]])
    np.testing.assert_allclose(
        poly.signed_distance(X)[:, 0], [1.0, -1.0, -0.5, np.sqrt(2.0), 1.0], atol=1e-12
    )


def test_polygon_normal_is_distance_gradient_off_the_medial_axis(rng):
    poly = Polygon(U_SHAPE)
    X = rng.uniform(-2, 8, size=(300, 2))
    grad = fd_gradient(lambda P: poly.signed_distance(P)[:, 0], X, h=1e-7)
    n = poly.normal(X, np.zeros(len(X), dtype=np.intp))
    # Where the nearest boundary feature switches (medial axis), the gradient jumps; FD across a
    # jump is not a gradient. Keep the points where FD is a unit vector, i.e. smooth ones.
    smooth = np.abs(np.linalg.norm(grad, axis=1) - 1.0) < 1e-5
    assert smooth.sum() > 250
    np.testing.assert_allclose(n[smooth], grad[smooth], atol=1e-5)
    nearest = X - poly.signed_distance(X) * n
    on_edge = shapely.distance(ShapelyPolygon(U_SHAPE).exterior, shapely.points(nearest))
    np.testing.assert_allclose(on_edge, 0.0, atol=1e-9)


def test_world_query_returns_pairs_within_radius_and_clearance(rng):
    world = World(
        [
            Circles(np.array([[0.0, 0.0], [5.0, 0.0]]), np.array([1.0, 0.5])),
            Polygon(SQUARE + 8, field="nearest"),
        ],
        dim=2,
    )
    X = rng.uniform(-3, 12, size=(100, 2))
    dense = world.signed_distance(X)
    c = world.query(X, radius=2.0)
    want = set(zip(*np.nonzero(dense < 2.0), strict=True))
    assert set(zip(c.uav.tolist(), c.obstacle.tolist(), strict=True)) == want
    np.testing.assert_allclose(c.dist, dense[c.uav, c.obstacle])
    np.testing.assert_allclose(c.clearance, dense.min(axis=1))
    np.testing.assert_allclose(np.linalg.norm(c.normal, axis=1), 1.0)


def test_world_without_obstacles_has_infinite_clearance():
    c = World([], dim=3).query(np.zeros((4, 3)), radius=1.0)
    assert c.uav.size == 0 and c.normal.shape == (0, 3)
    assert np.isinf(c.clearance).all()


def test_world_nearest_point_is_on_the_nearest_surface(rng):
    world = World(
        [Circles(np.array([[0.0, 0.0], [5.0, 0.0]]), np.array([1.0, 0.5])), Polygon(SQUARE + 8)],
        dim=2,
    )
    X = rng.uniform(-3, 12, size=(200, 2))
    which, rho, point = world.nearest(X)
    dense = world.signed_distance(X)
    np.testing.assert_array_equal(which, dense.argmin(axis=1))
    np.testing.assert_allclose(rho, dense.min(axis=1))
    np.testing.assert_allclose(np.linalg.norm(X - point, axis=1), np.abs(rho), atol=1e-12)
    on_surface = world.signed_distance(point)[np.arange(len(X)), which]
    np.testing.assert_allclose(on_surface, 0.0, atol=1e-9)


def test_polygon_edge_elements_are_segment_distances(rng):
    poly = Polygon(U_SHAPE)
    X = rng.uniform(-2, 8, size=(300, 2))
    X = X[~shapely.contains(ShapelyPolygon(U_SHAPE), shapely.points(X))]
    world = World([poly], dim=2)
    c = world.query(X, radius=1.5)
    edges = [shapely.LineString([U_SHAPE[k], U_SHAPE[(k + 1) % 8]]) for k in range(8)]
    want = np.array([[shapely.distance(e, shapely.Point(x)) for e in edges] for x in X])
    assert c.uav.size == int(np.sum(want < 1.5))
    np.testing.assert_allclose(np.sort(c.dist), np.sort(want[want < 1.5]), atol=1e-12)
    np.testing.assert_allclose(c.clearance, want.min(axis=1), atol=1e-12)


def _repulsion_direction(field, points):
    world = World([Polygon(U_SHAPE, field=field)], dim=2)
    c = world.query(points, radius=3.0)
    w = (1 / c.dist - 1 / 3.0) / c.dist**2
    F = np.zeros_like(points)
    np.add.at(F, c.uav, w[:, None] * c.normal)
    return np.arctan2(F[:, 1], F[:, 0])


def test_edge_field_is_smooth_across_an_inside_corner_where_nearest_jumps():
    """Cross the bisector of the U's inside corner at (4, 2): the nearest-point repulsion turns
    by 90 degrees in one step; the edge-sum repulsion turns smoothly."""
    t = np.linspace(-0.3, 0.3, 61)
    points = np.stack([3.6 + t, 2.4 + t], axis=1)  # across the bisector y - 2 = -(x - 4)
    for field, limit in (("edges", np.radians(5)), ("nearest", None)):
        turn = np.abs(np.diff(np.unwrap(_repulsion_direction(field, points))))
        if limit is None:
            assert turn.max() > np.radians(80)
        else:
            assert turn.max() < limit


@pytest.mark.parametrize("d", [2, 3])
def test_box_distance_and_normal(d, rng):
    lows, highs = np.zeros((1, d)), np.arange(1, d + 1, dtype=float)[None]
    boxes = Boxes(lows, highs)
    X = rng.uniform(-2, 5, size=(300, d))
    rho = boxes.signed_distance(X)[:, 0]
    clipped = np.clip(X, lows[0], highs[0])
    outside = np.any(X != clipped, axis=1)
    np.testing.assert_allclose(rho[outside], np.linalg.norm(X - clipped, axis=1)[outside])
    inside_depth = np.minimum(X - lows[0], highs[0] - X).min(axis=1)
    np.testing.assert_allclose(rho[~outside], -inside_depth[~outside])
    grad = fd_gradient(lambda P: boxes.signed_distance(P)[:, 0], X, h=1e-7)
    smooth = np.abs(np.linalg.norm(grad, axis=1) - 1.0) < 1e-5
    n = boxes.normal(X, np.zeros(len(X), dtype=np.intp))
    np.testing.assert_allclose(n[smooth], grad[smooth], atol=1e-5)


def test_segments_clear_sees_a_thin_wall_and_keeps_the_clearance():
    """A wall 0.01 thick between two points blocks the segment; one passing 0.2 above its
    end is clear, but not when 0.3 of clearance is asked for."""
    wall = World([Boxes(np.array([[0.0, -1.0]]), np.array([[0.01, 1.0]]))], dim=2)
    start = np.array([[-5.0, 0.0], [-5.0, 1.2], [-5.0, 1.2]])
    end = np.array([[5.0, 0.0], [5.0, 1.2], [5.0, 1.2]])
    np.testing.assert_array_equal(wall.segments_clear(start[:2], end[:2]), [False, True])
    assert not wall.segments_clear(start[2:], end[2:], clearance=0.3)[0]
    assert wall.segments_clear(start[2:], end[2:], clearance=0.1)[0]


U_VERTICES = [[-2, -2], [2, -2], [2, 2], [1, 2], [1, -1], [-1, -1], [-1, 2], [-2, 2]]


def _crossed_by_sampling(shape, start, end, samples=4001):
    """Slow reference: dense points along each segment, any inside or on the surface."""
    s = np.linspace(0.0, 1.0, samples)
    out = np.zeros((start.shape[0], shape.count), dtype=bool)
    for p in range(start.shape[0]):
        points = start[p] + s[:, None] * (end[p] - start[p])
        out[p] = (shape.signed_distance(points) <= 1e-9).any(axis=0)
    return out


@pytest.mark.parametrize(
    "shape",
    [
        Circles(np.array([[0.0, 0.0], [3.0, 1.0]]), np.array([1.0, 0.5])),
        Circles(np.array([[0.0, 0.0, 0.0]]), np.array([1.0])),
        Boxes(np.array([[-1.0, -1.0], [2.0, 2.0]]), np.array([[1.0, -0.99], [3.0, 4.0]])),
        Boxes(np.array([[-1.0, -1.0, -1.0]]), np.array([[1.0, 1.0, 0.0]])),
        Polygon(np.array(U_VERTICES)),
    ],
    ids=["circles", "sphere", "boxes incl. a thin one", "box 3D", "U polygon"],
)
def test_segment_crossing_is_exact_against_dense_sampling(shape, rng):
    d = shape.dim
    start = rng.uniform(-5, 5, size=(300, d))
    end = start + rng.normal(scale=3.0, size=(300, d))
    got = shape.crossed(start, end)
    want = _crossed_by_sampling(shape, start, end)
    # Sampling can miss a graze shorter than its spacing; it never sees a crossing that
    # is not there. So every sampled hit is found, and misses are rare grazes only.
    assert (got | ~want).all()
    assert (got & ~want).sum() <= 3
    assert got.any() and (~got).any()


def test_a_segment_through_a_thin_wall_is_crossed_though_both_ends_are_outside():
    wall = Boxes(np.array([[5.0, -5.0]]), np.array([[5.001, 5.0]]))
    start, end = np.array([[0.0, 0.0], [0.0, 0.0]]), np.array([[10.0, 0.0], [4.9, 0.0]])
    assert (wall.signed_distance(np.vstack([start, end])) > 0).all()
    assert wall.crossed(start, end)[:, 0].tolist() == [True, False]


#: Worlds for the tracing's exact first test: circles, a box thinner than the least advance
#: of the larger clearances, the U polygon, spheres and a 3D box.
TRACED_WORLDS = [
    World(
        [
            Circles(np.array([[0.0, 0.0], [3.0, 1.0]]), np.array([1.0, 0.5])),
            Boxes(np.array([[-3.0, 2.0]]), np.array([[-2.95, 4.0]])),
            Polygon(np.array(U_VERTICES) + np.array([0.0, -4.5])),
        ],
        dim=2,
    ),
    World(
        [
            Circles(np.array([[0.0, 0.0, 0.0], [2.0, 1.0, 0.0]]), np.array([1.0, 0.3])),
            Boxes(np.array([[-3.0, -1.0, -1.0]]), np.array([[-2.9, 1.0, 1.0]])),
        ],
        dim=3,
    ),
]


@pytest.mark.parametrize("world", TRACED_WORLDS, ids=["2D", "3D"])
@pytest.mark.parametrize("clearance", [0.02, 0.3, 1.5])
def test_a_crossed_segment_is_blocked_without_tracing_as_the_tracing_finds(
    world, clearance, rng, monkeypatch
):
    """The exact test before the tracing changes no answer: every segment that meets an
    obstacle is one the tracing alone finds blocked (segments from all around, many grazing
    an obstacle within the clearance)."""
    d = world.dim
    side = 6.0 if d == 2 else 3.0
    start = rng.uniform(-side, side, size=(1500, d))
    end = start + rng.normal(scale=side / 2, size=(1500, d))
    end[:300] = start[:300] + rng.normal(scale=0.1, size=(300, d))  # short ones, as in steering
    fast = world.segments_clear(start, end, clearance)
    monkeypatch.setattr(geometry, "EXACT_FIRST_OBSTACLES", -1)
    traced = world.segments_clear(start, end, clearance)
    crossed = world.crossed(start, end)
    np.testing.assert_array_equal(fast, traced)
    assert not traced[crossed].any()
    # Many meet an obstacle, many are clear, and some are blocked only by the clearance.
    assert crossed.sum() > 90 and traced.sum() > 500 and (~traced & ~crossed).sum() >= 5


def test_segments_clear_without_clearance_sees_a_wall_thinner_than_its_advance():
    """Sphere tracing advances at least a quarter of the segment where it grazes a wall; with
    no clearance asked for the answer is the exact crossing test, so a 0.01 cross wall behind
    a grazed one is seen."""
    walls = World(
        [Boxes(np.array([[0.0, -1.0], [1.0, -5.0]]), np.array([[10.0, -0.005], [1.01, 5.0]]))],
        dim=2,
    )
    start, end = np.array([[0.0, 0.0], [2.0, 0.0]]), np.array([[10.0, 0.0], [10.0, 0.0]])
    np.testing.assert_array_equal(walls.segments_clear(start, end), [False, True])
    np.testing.assert_array_equal(walls.segments_clear(start, end), ~walls.crossed(start, end))
