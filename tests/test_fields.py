"""Potential fields as maths: forces are minus the gradients of their potentials (central
finite differences), repulsion vanishes beyond rho0 and points away from obstacles, the
vectorized code equals a slow per-UAV loop, and the invariances hold."""

from __future__ import annotations

import numpy as np
import pytest

from swarmfield.method.fields import aapf, apf
from swarmfield.model import topology
from swarmfield.model.geometry import Circles, Polygon, World

RHO0, K_REP, B = 3.0, 3.0, 0.9
OFFSETS = np.array([[0, 0], [1, -1], [1, 1], [2, -2], [2, 2]], dtype=float)
EDGES = [(0, 1), (0, 3), (0, 4), (1, 2), (2, 3), (3, 4)]
ADJ = topology.adjacency(5, EDGES)
LAP = topology.laplacian(ADJ)
DIRECTED = np.array([(i, j) for i, j in EDGES] + [(j, i) for i, j in EDGES])


def world_2d() -> World:
    return World(
        [
            Circles(np.array([[0.0, 0.0], [4.0, 1.0]]), np.array([0.5, 0.8])),
            Polygon(np.array([[-4, -4], [-2, -4], [-2, -1], [-4, -1]], dtype=float)),
        ],
        dim=2,
    )


def per_uav_fd(potential, X, h=1e-6):
    """d U_i / d X_i by central differences, moving one UAV at a time."""
    n, d = X.shape
    grad = np.zeros_like(X)
    for i in range(n):
        for k in range(d):
            Xp, Xm = X.copy(), X.copy()
            Xp[i, k] += h
            Xm[i, k] -= h
            grad[i, k] = (potential(Xp)[i] - potential(Xm)[i]) / (2 * h)
    return grad


def points_in_zones(rng, world, n, lo=0.3, hi=2.7):
    """Random points whose clearance lies in (lo, hi): inside influence zones, off surfaces."""
    out = []
    while len(out) < n:
        p = rng.uniform(-5, 6, size=(1, 2))
        c = world.signed_distance(p).min()
        if lo < c < hi:
            out.append(p[0])
    return np.array(out)


def test_apf_attraction_is_minus_gradient(rng):
    X, goals = rng.normal(size=(5, 3)), rng.normal(size=(5, 3))
    k = rng.uniform(0.5, 3, size=5)
    np.testing.assert_allclose(
        apf.attraction(X, goals, k),
        -per_uav_fd(lambda P: apf.attraction_potential(P, goals, k), X),
        atol=1e-6,
    )


@pytest.mark.parametrize("dist", [0.2, 1.0, 2.9])
def test_apf_repulsion_matches_eq9_closed_form(dist):
    world = World([Circles(np.zeros((1, 2)), np.array([1.0]))], dim=2)
    X = np.array([[1.0 + dist, 0.0]])
    F = apf.repulsion(world.query(X, RHO0), 1, K_REP, RHO0)
    want = K_REP * (1 / dist - 1 / RHO0) / dist**2
    np.testing.assert_allclose(F, [[want, 0.0]], rtol=1e-12)


def test_apf_repulsion_is_minus_gradient(rng):
    world = world_2d()
    X = points_in_zones(rng, world, 30)
    pot = lambda P: apf.repulsion_potential(world.query(P, RHO0), len(P), K_REP, RHO0)  # noqa: E731
    F = apf.repulsion(world.query(X, RHO0), len(X), K_REP, RHO0)
    np.testing.assert_allclose(F, -per_uav_fd(pot, X), rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("field", ["apf", "aapf"])
def test_repulsion_is_zero_beyond_rho0_and_points_away(rng, field):
    world = World([Circles(np.zeros((1, 2)), np.array([1.0]))], dim=2)
    angles = rng.uniform(0, 2 * np.pi, size=200)
    r = rng.uniform(1.05, 1.0 + 2 * RHO0, size=200)
    X = np.stack([r * np.cos(angles), r * np.sin(angles)], axis=1)
    goals = X + 5.0 * np.stack([np.cos(angles), np.sin(angles)], axis=1)  # goal behind the UAV
    c = world.query(X, RHO0)
    if field == "apf":
        F = apf.repulsion(c, len(X), K_REP, RHO0)
    else:
        F = aapf.repulsion(c, X, goals, K_REP, RHO0, B)
    beyond = r - 1.0 >= RHO0
    assert np.all(F[beyond] == 0.0)
    radial = np.einsum("nd,nd->n", F, X / r[:, None])
    assert np.all(radial[~beyond] > 0)


def test_aapf_formation_attraction_is_minus_gradient_of_eq11(rng):
    X = rng.normal(scale=3, size=(5, 2))
    goals = rng.normal(scale=3, size=(5, 2))
    k = rng.uniform(0.5, 5, size=5)
    F = aapf.formation_attraction(X, goals, OFFSETS, LAP, k)
    pot = lambda P: aapf.formation_potential(P, goals, OFFSETS, DIRECTED, k)  # noqa: E731
    np.testing.assert_allclose(F, -per_uav_fd(pot, X), rtol=1e-6, atol=1e-6)


def test_gain_readings_on_a_hand_computed_three_uav_chain():
    """Three UAVs on a line, links 1-2 and 2-3, offsets D = (0, 0), (1, 0), (2, 0).

    Positions (0, 0), (-1, 1), (-3, 0); targets (5, 0), X_1 - D_2 = (-1, 0), X_1 - D_3 = (-2, 0);
    gains k = (4, 2, 1), k_att0 = 3. With Y = X + D: Y_1 = (0, 0), Y_2 = (0, 1), Y_3 = (-1, 0),
    so the consensus sums are (L Y)_1 = Y_1 - Y_2 = (0, -1), (L Y)_2 = 2 Y_2 - Y_1 - Y_3 =
    (1, 2), (L Y)_3 = Y_3 - Y_2 = (-1, -1).
    """
    X = np.array([[0.0, 0.0], [-1.0, 1.0], [-3.0, 0.0]])
    offsets = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    goals = np.array([[5.0, 0.0], [-1.0, 0.0], [-2.0, 0.0]])
    lap = topology.laplacian(topology.adjacency(3, [(0, 1), (1, 2)])).toarray()
    k = np.array([4.0, 2.0, 1.0])
    # goal terms -k_i (X_i - X_gi): (20, 0), (0, -2), (1, 0)
    goal_only = aapf.formation_attraction(X, goals, offsets, lap, k, 3.0)
    np.testing.assert_allclose(goal_only, [[20, 3], [-3, -8], [4, 3]])
    both = aapf.formation_attraction(X, goals, offsets, lap, k)
    np.testing.assert_allclose(both, [[20, 4], [-2, -6], [2, 1]])
    # The potentials of both readings have these forces as their per-UAV gradients.
    directed = np.array([(0, 1), (1, 0), (1, 2), (2, 1)])
    for c in (3.0, None):
        pot = lambda P, c=c: aapf.formation_potential(P, goals, offsets, directed, k, c)  # noqa: E731
        force = aapf.formation_attraction(X, goals, offsets, lap, k, c)
        np.testing.assert_allclose(force, -per_uav_fd(pot, X), rtol=1e-6, atol=1e-6)


def test_eq11_per_uav_terms_sum_to_the_global_potential(rng):
    """Summing the per-UAV consensus halves gives the double sum of eq. 11 with its 1/4."""
    X = rng.normal(size=(5, 2))
    goals = X + 0.0  # goal terms vanish; only the consensus sum is left
    k = np.full(5, 2.0)
    Y = X + OFFSETS
    a = ADJ.toarray()
    double_sum = (
        0.25 * 2.0 * sum(a[i, j] * np.sum((Y[i] - Y[j]) ** 2) for i in range(5) for j in range(5))
    )
    per_uav = aapf.formation_potential(X, goals, OFFSETS, DIRECTED, k)
    np.testing.assert_allclose(per_uav.sum() / 2, double_sum)


def test_eq13_sign_corrected_formation_is_an_equilibrium():
    """Leader at its goal and followers in their slots: no attraction at all. The printed sign
    of eq. 13 would leave a force pushing the followers to the mirror image."""
    goal = np.array([50.0, 11.0])
    X = goal - OFFSETS
    goals = X[0] - OFFSETS
    goals[0] = goal
    F = aapf.formation_attraction(X, goals, OFFSETS, LAP, np.ones(5))
    np.testing.assert_allclose(F, 0.0, atol=1e-12)
    printed = -(X - goals) - (LAP @ (X - OFFSETS))
    assert np.abs(printed).max() > 1.0


def test_aapf_repulsion_is_minus_gradient_of_eq12(rng):
    world = world_2d()
    X = points_in_zones(rng, world, 30)
    goals = rng.uniform(-5, 6, size=X.shape)

    def pot(P):
        return aapf.repulsion_potential(world.query(P, RHO0), P, goals, K_REP, RHO0, B)

    F = aapf.repulsion(world.query(X, RHO0), X, goals, K_REP, RHO0, B)
    np.testing.assert_allclose(F, -per_uav_fd(pot, X, h=1e-7), rtol=1e-5, atol=1e-5)


def test_aapf_repulsion_splits_into_away_and_toward_goal_terms():
    """Eqs. 15 and 16 by hand for one UAV and one circle."""
    world = World([Circles(np.zeros((1, 2)), np.array([1.0]))], dim=2)
    X = np.array([[0.0, 2.0]])
    goal = np.array([[4.0, 2.0]])
    rho, rho_g = 1.0, 4.0
    gap = 1 / rho - 1 / RHO0
    rep1 = K_REP * gap / rho**2 * rho_g**B * np.array([0.0, 1.0])
    rep2 = -B / 2 * K_REP * gap**2 * rho_g ** (B - 1) * np.array([-1.0, 0.0])
    F = aapf.repulsion(world.query(X, RHO0), X, goal, K_REP, RHO0, B)
    np.testing.assert_allclose(F[0], rep1 + rep2, rtol=1e-12)
    assert rep2[0] > 0  # F_rep2 pulls toward the goal


def test_aapf_repulsion_at_the_goal_is_finite():
    world = World([Circles(np.zeros((1, 2)), np.array([1.0]))], dim=2)
    X = np.array([[0.0, 2.0]])
    F = aapf.repulsion(world.query(X, RHO0), X, X.copy(), K_REP, RHO0, B)
    assert np.isfinite(F).all()


def slow_elements(world, x):
    """(distance, unit normal) of every repulsion element seen from one point ``x``: circles
    whole, polygon edges one by one (segment distance)."""
    out = []
    for shape in world.shapes:
        if isinstance(shape, Polygon):
            v = shape.vertices
            for e in range(len(v)):
                a, b = v[e], v[(e + 1) % len(v)]
                s = np.clip(np.dot(x - a, b - a) / np.dot(b - a, b - a), 0, 1)
                gap = x - (a + s * (b - a))
                out.append((np.linalg.norm(gap), gap / np.linalg.norm(gap)))
        else:
            for o in range(shape.count):
                gap = x - shape.centers[o]
                out.append((np.linalg.norm(gap) - shape.radii[o], gap / np.linalg.norm(gap)))
    return out


def slow_resultant(X, goals, k, world):
    """Eq. 10 with eqs. 13-16, one UAV and one obstacle at a time, no vectorization."""
    n = X.shape[0]
    a = ADJ.toarray()
    F = np.zeros_like(X)
    for i in range(n):
        f = -k[i] * (X[i] - goals[i])
        for j in range(n):
            f -= k[i] * a[i, j] * ((X[i] + OFFSETS[i]) - (X[j] + OFFSETS[j]))
        rho_g = np.linalg.norm(X[i] - goals[i])
        for rho, grad in slow_elements(world, X[i]):
            if rho >= RHO0:
                continue
            gap = 1 / rho - 1 / RHO0
            f += K_REP * gap / rho**2 * rho_g**B * grad
            f -= B / 2 * K_REP * gap**2 * rho_g ** (B - 1) * (X[i] - goals[i]) / rho_g
        F[i] = f
    return F


def test_vectorized_resultant_equals_slow_loop(rng):
    world = world_2d()
    for _ in range(5):
        X = points_in_zones(rng, world, 5, lo=0.3, hi=5.0)
        goals = X[0] - OFFSETS
        goals[0] = rng.uniform(-5, 6, size=2)
        k = rng.uniform(0.5, 5, size=5)
        c = world.query(X, RHO0)
        F = aapf.formation_attraction(X, goals, OFFSETS, LAP, k) + aapf.repulsion(
            c, X, goals, K_REP, RHO0, B
        )
        np.testing.assert_allclose(F, slow_resultant(X, goals, k, world), rtol=1e-10, atol=1e-10)


def test_fields_are_translation_invariant(rng):
    shift = np.array([17.0, -3.0])
    world = World([Circles(np.array([[0.0, 0.0]]), np.array([0.5]))], dim=2)
    moved = World([Circles(np.array([[0.0, 0.0]]) + shift, np.array([0.5]))], dim=2)
    X = points_in_zones(rng, world, 5, lo=0.3, hi=2.5)
    goals = rng.normal(size=(5, 2))
    k = np.full(5, 3.0)

    def resultant(X, goals, world):
        c = world.query(X, RHO0)
        return aapf.formation_attraction(X, goals, OFFSETS, LAP, k) + aapf.repulsion(
            c, X, goals, K_REP, RHO0, B
        )

    np.testing.assert_allclose(
        resultant(X, goals, world), resultant(X + shift, goals + shift, moved), atol=1e-9
    )


def test_repulsion_is_mirror_symmetric():
    """Mirroring the scene across the x axis mirrors the force."""
    world = World([Circles(np.array([[0.0, 0.0]]), np.array([0.5]))], dim=2)
    X = np.array([[-1.5, 0.7]])
    goal = np.array([[5.0, 0.4]])
    flip = np.array([1.0, -1.0])
    F = aapf.repulsion(world.query(X, RHO0), X, goal, K_REP, RHO0, B)
    G = aapf.repulsion(world.query(X * flip, RHO0), X * flip, goal * flip, K_REP, RHO0, B)
    np.testing.assert_allclose(G, F * flip, atol=1e-12)


def test_adaptive_gain_cases_of_eq18():
    h, tau = np.full(3, 13.0), np.full(3, 27.0)
    in_zone = np.array([True, False, False])
    rho_g = np.array([5.0, 0.1, 5.0])
    k = aapf.adaptive_gain(in_zone, rho_g, 3.0, h, tau, 0.2)
    np.testing.assert_allclose(k, [3.0, 13 * 3.0, 27 * 3.0 / (5.0 + 1e-8)])
