"""Culled queries (k-d tree of bounding spheres) against the dense specification."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import SCENARIOS
from swarmfield.engine.simulate import simulate
from swarmfield.model import geometry
from swarmfield.model.geometry import Boxes, Circles, Polygon, World
from swarmfield.model.scenario import load_scenario, scenario_from_dict
from swarmfield.studies.traps import trap_world


def random_world(rng: np.random.Generator, d: int, m: int) -> World:
    """Circles of mixed sizes, boxes (some long and thin), and in 2D a concave polygon."""
    centres = rng.uniform(0, 20, size=(m, d))
    radii = rng.uniform(0.05, 1.5, size=m)
    lows = rng.uniform(0, 20, size=(m // 2, d))
    sizes = rng.uniform(0.05, 0.6, size=(m // 2, d))
    sizes[::3, 0] = 6.0  # long walls: their bounding spheres are far bigger than they are
    shapes = [Circles(centres, radii), Boxes(lows, lows + sizes)]
    if d == 2:
        u = np.array([[0, 0], [4, 0], [4, 3], [3, 3], [3, 1], [1, 1], [1, 3], [0, 3]], float)
        shapes.append(Polygon(u + 8.0))
    return World(shapes, dim=d)


def both_ways(monkeypatch, fn):
    """``fn()`` with every shape answered densely, then with every shape culled."""
    monkeypatch.setattr(geometry, "DENSE_PAIRS", 10**12)
    dense = fn()
    monkeypatch.setattr(geometry, "DENSE_PAIRS", 0)
    return dense, fn()


@pytest.mark.parametrize("d", [2, 3])
def test_culled_contacts_equal_the_dense_ones_exactly(d, rng, monkeypatch):
    world = random_world(rng, d, 60)
    X = rng.uniform(-3, 23, size=(400, d))
    for radius in (0.3, 2.0, 7.0):
        dense, culled = both_ways(monkeypatch, lambda r=radius: world.query(X, r))
        assert dense.uav.size > 0
        for field in ("uav", "obstacle", "dist", "normal", "clearance"):
            np.testing.assert_array_equal(getattr(culled, field), getattr(dense, field))


@pytest.mark.parametrize("d", [2, 3])
def test_culled_nearest_obstacle_equals_dense_argmin_and_min(d, rng, monkeypatch):
    world = random_world(rng, d, 80)
    # Points inside, near, and far outside the obstacles (far: many candidates per bound).
    X = np.vstack([rng.uniform(-3, 23, size=(300, d)), rng.uniform(-200, 200, size=(50, d))])
    (w0, rho0), (w1, rho1) = both_ways(monkeypatch, lambda: world.nearest_obstacle(X))
    full = world.signed_distance(X)
    np.testing.assert_array_equal(w0, full.argmin(axis=1))
    np.testing.assert_array_equal(rho0, full.min(axis=1))
    np.testing.assert_array_equal(w1, w0)
    np.testing.assert_array_equal(rho1, rho0)


def test_equal_circles_tie_to_the_lowest_index(monkeypatch):
    world = World([Circles(np.array([[1.0, 0], [-1, 0], [0, 1], [0, -1]]), np.ones(4))], 2)
    X = np.zeros((3, 2))
    dense, culled = both_ways(monkeypatch, lambda: world.nearest_obstacle(X))
    np.testing.assert_array_equal(dense[0], [0, 0, 0])
    np.testing.assert_array_equal(culled[0], dense[0])


def test_culled_memory_grows_with_contacts_not_with_pairs(rng, monkeypatch):
    """1,000 UAVs among 20,000 small circles: the dense answer would hold 2e7 distances."""
    import tracemalloc

    monkeypatch.setattr(geometry, "DENSE_PAIRS", 0)
    world = World([Circles(rng.uniform(0, 1000, (20_000, 2)), np.full(20_000, 0.2))], 2)
    X = rng.uniform(0, 1000, (1000, 2))
    world.query(X, 3.0)  # builds the tree
    tracemalloc.start()
    c = world.query(X, 3.0)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 2e6  # the dense (n, m) float array alone is 1.6e8 bytes
    assert np.isfinite(c.clearance).all()


def runs_both_ways(monkeypatch, scenario):
    return both_ways(monkeypatch, lambda: simulate(scenario))


@pytest.mark.parametrize(
    "name",
    ["example-open", "example-crossing", "example-moving", "example-3d-trap", "paper-4.2-complex"],
)
def test_culled_runs_fly_the_dense_trajectories(name, monkeypatch):
    sc = load_scenario(SCENARIOS / f"{name}.yaml", ["sim.t_max=2"])
    dense, culled = runs_both_ways(monkeypatch, sc)
    assert culled.steps == dense.steps and culled.status == dense.status
    np.testing.assert_allclose(culled.X, dense.X, rtol=0, atol=1e-9)


@pytest.mark.parametrize("index", range(4))
def test_culled_trap_runs_fly_the_dense_trajectories(index, monkeypatch):
    _, data = trap_world(seed=3, index=index)
    dense, culled = runs_both_ways(monkeypatch, scenario_from_dict(data))
    assert culled.status == dense.status and culled.steps == dense.steps
    assert culled.events == dense.events
    np.testing.assert_allclose(culled.X, dense.X, rtol=0, atol=1e-9)
