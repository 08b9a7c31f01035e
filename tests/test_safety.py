"""The safety filter (``planner.safety``): the exact programme against hand-computed answers
and a real solver, the decentralized filter against the centralized one, and runs in which
the filter, not the simulator, keeps bodies apart."""

from __future__ import annotations

from itertools import combinations

import numpy as np
import pytest

from swarmfield import scenario_from_dict, simulate
from swarmfield.errors import ScenarioError
from swarmfield.method.safety import SafetyFilter, project
from swarmfield.model.vehicle import limit_norm

clarabel = pytest.importorskip("clarabel", reason="the test extra has clarabel")
sparse = pytest.importorskip("scipy.sparse")


def _qp(u0: np.ndarray, A: np.ndarray, b: np.ndarray, balls: list[tuple[slice, float]]):
    """``min |u - u0|^2, A u <= b, |u[s]| <= v`` for each ``(s, v)``, by Clarabel."""
    m = u0.shape[0]
    rows, rhs, cones = [A], [b], [clarabel.NonnegativeConeT(A.shape[0])]
    for s, v in balls:
        block = np.zeros((1 + s.stop - s.start, m))
        block[1:, s] = -np.eye(s.stop - s.start)
        rows.append(block)
        rhs.append(np.r_[v, np.zeros(s.stop - s.start)])
        cones.append(clarabel.SecondOrderConeT(1 + s.stop - s.start))
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = 1e-10
    solver = clarabel.DefaultSolver(
        sparse.csc_matrix(2 * np.eye(m)), -2 * u0, sparse.csc_matrix(np.vstack(rows)),
        np.concatenate(rhs), cones, settings,
    )  # fmt: skip
    sol = solver.solve()
    assert str(sol.status) in ("Solved", "AlmostSolved"), sol.status
    return np.array(sol.x)


def _scenario(start, radius=0.5, obstacles=(), safety=None, **uavs):
    n = len(start)
    return scenario_from_dict(
        {
            "sim": {"dt": 0.01, "t_max": 5, "tol": 0.05, "engine": "numpy"},
            "uavs": {"start": start, "radius": radius, **uavs},
            "formation": {
                "goal": [30.0, 0.0],
                "offsets": [[0.0, 0.0]] + [[0.0, 3.0 * k] for k in range(1, n)],
                "edges": [[1, k] for k in range(2, n + 1)],
            },
            "obstacles": list(obstacles),
            "planner": {"name": "apf", "safety": safety if safety is not None else {}},
        }
    )


def test_project_against_a_real_solver_on_random_programmes():
    rng = np.random.default_rng(5)
    for d in (2, 3):
        for _ in range(60):
            k = int(rng.integers(1, 7))
            A = rng.normal(size=(k, d))
            b = rng.normal(size=k)
            u0 = rng.normal(size=d) * 3
            v = float(rng.uniform(0.5, 4.0))
            u, ok = project(u0, A, b, v)
            if not ok:  # infeasible: a real solver must agree there is no point
                continue
            ref = _qp(u0, A, b, [(slice(0, d), v)])
            assert np.all(A @ u <= b + 1e-9) and np.linalg.norm(u) <= v + 1e-9
            # the interior-point answer approaches the sphere's optimum to about 1e-5 in the
            # point and 1e-9 in the cost; the exact one is feasible and never costlier
            cost, best = (u - u0) @ (u - u0), (ref - u0) @ (ref - u0)
            assert cost <= best + 1e-9 * (1 + best)
            np.testing.assert_allclose(u, ref, atol=1e-4)


def test_project_keeps_a_feasible_velocity_and_refuses_contradictions():
    u0 = np.array([0.3, -0.2])
    u, ok = project(u0, np.array([[1.0, 0.0]]), np.array([1.0]), 2.0)
    assert ok and np.array_equal(u, u0)
    # x <= -1 and x >= 1 at once: no velocity
    u, ok = project(u0, np.array([[1.0, 0.0], [-1.0, 0.0]]), np.array([-1.0, -1.0]))
    assert not ok and np.array_equal(u, np.zeros(2))


def test_head_on_pair_gets_the_hand_computed_minimal_change():
    """UAVs at (-1, 0) and (1, 0), bodies 0.5, margin 0: D = 1, h = |x_1 - x_2|^2 - D^2 = 3.
    UAV 1's half of the pair constraint, -2 (x_1 - x_2) . u_1 <= gamma h / 2, is
    4 u_x <= 1.5 at gamma = 1: u_x <= 0.375; UAV 2's, -4 u_x <= 1.5. The sideways component is
    untouched (the constraint's normal is along x)."""
    sc = _scenario([[-1.0, 0.0], [1.0, 0.0]], safety={"gamma": 1, "margin": 0})
    u = SafetyFilter(sc).filter(0.0, sc.start, np.array([[1.0, 0.2], [-1.0, 0.0]]))
    np.testing.assert_allclose(u, [[0.375, 0.2], [-0.375, 0.0]], atol=1e-12)


def _centralized(X, u0, centre, r, radius, margin, v_max):
    """The centralized programme of the same barriers (gamma 2), built from the geometry:
    every obstacle half-space and every whole pair constraint, solved by Clarabel."""
    n = X.shape[0]
    rows, rhs = [], []
    for i in range(n):
        gap = np.linalg.norm(X[i] - centre)
        row = np.zeros(2 * n)
        row[2 * i : 2 * i + 2] = -(X[i] - centre) / gap
        rows.append(row)
        rhs.append(2 * (gap - r - radius - margin))
    for i, j in combinations(range(n), 2):
        dx = X[i] - X[j]
        row = np.zeros(2 * n)
        row[2 * i : 2 * i + 2], row[2 * j : 2 * j + 2] = -2 * dx, 2 * dx
        rows.append(row)
        rhs.append(2 * (dx @ dx - (2 * radius + margin) ** 2))
    A, b = np.array(rows).reshape(-1, 2 * n), np.array(rhs)
    balls = [(slice(2 * i, 2 * i + 2), v_max) for i in range(n)]
    return A, b, _qp(u0.ravel(), A, b, balls)


def _swarm(X, u0):
    obstacle = {"circle": {"center": [2.0, -1.5], "radius": 1.0}}
    sc = _scenario(X.tolist(), radius=0.3, obstacles=[obstacle], v_max=3.0,
                   safety={"gamma": 2, "margin": 0.05, "reach": 50})  # fmt: skip
    return SafetyFilter(sc).filter(0.0, X, u0)


def test_decentralized_filter_keeps_every_centralized_constraint():
    """Random small swarms near a circle: the decentralized velocities satisfy every whole pair
    constraint and every obstacle constraint of the centralized programme (the halves add up
    to the whole), so they cost at least its optimum. They cost more where one UAV of a pair
    could have given way for both (over these 25 cases the ratio runs from 1 to about 23)."""
    rng = np.random.default_rng(11)
    centre = np.array([2.0, -1.5])
    for _ in range(25):
        n = int(rng.integers(2, 5))
        X = rng.uniform(0, 4, size=(n, 2))
        while min(np.linalg.norm(X[i] - X[j]) for i, j in combinations(range(n), 2)) < 1.0:
            X = rng.uniform(0, 4, size=(n, 2))
        u0 = rng.normal(size=(n, 2)) * 2
        u = _swarm(X, u0)
        A, b, ref = _centralized(X, u0, centre, 1.0, 0.3, 0.05, 3.0)
        assert np.all(A @ u.ravel() <= b + 1e-9)
        assert np.all(np.linalg.norm(u, axis=1) <= 3.0 + 1e-9)
        assert np.sum((u - u0) ** 2) >= np.sum((ref - u0.ravel()) ** 2) - 1e-6


def test_decentralized_filter_equals_the_centralized_one_where_the_burden_is_shared_evenly():
    """Where the optimum shares each pair's constraint evenly (a symmetric head-on pair) or no
    pair binds (UAVs apart, each near the circle), the two programmes have one solution."""
    centre = np.array([2.0, -1.5])
    cases = [
        (np.array([[1.0, 3.0], [3.0, 3.0]]), np.array([[1.5, 0.4], [-1.5, 0.4]])),
        (np.array([[0.2, -1.5], [3.8, -1.5]]), np.array([[2.0, 0.1], [-2.0, -0.3]])),
    ]
    for X, u0 in cases:
        u = _swarm(X, u0)
        _, _, ref = _centralized(X, u0, centre, 1.0, 0.3, 0.05, 3.0)
        assert not np.allclose(u, u0)  # the filter acted
        np.testing.assert_allclose(u.ravel(), ref, atol=1e-5)


def test_a_uav_driven_at_a_wall_stops_at_its_margin():
    """No repulsion (k_rep 0) and the goal beyond a wall: only the filter stops the UAV, a
    margin from the wall, and the simulator's step guard is off."""
    sc = scenario_from_dict(
        {
            "sim": {"dt": 0.01, "t_max": 6, "tol": 0.05, "engine": "numpy"},
            "uavs": {"start": [[0.0, 0.0]], "radius": 0.2, "v_max": 4.0},
            "formation": {"goal": [10.0, 0.0]},
            "obstacles": [{"box": {"min": [5.0, -5.0], "max": [6.0, 5.0]}}],
            "planner": {"name": "apf", "k_att0": 5, "k_rep": 0, "safety": {"margin": 0.1},
                        "controller": {"s": "sat", "phi": "linear"}},
        }
    )  # fmt: skip
    assert sc.sim.min_clearance is None
    r = simulate(sc)
    assert r.collisions == 0 and r.status == "stalled"  # held at the wall, it ends stalled
    gap = 5.0 - r.X[-1, 0, 0] - 0.2
    assert 0.1 - 1e-6 <= gap <= 0.1 + 0.01, gap  # at the margin, not short of it
    assert r.min_obstacle_clearance >= 0.2 + 0.1 - 1e-6


def test_a_moving_circle_is_dodged():
    """A circle of radius 1 coming head-on at 3 m/s down the path of a UAV flying north (4 m/s,
    8 m/s^2, no repulsion): without the filter it hits the UAV; with it nothing touches, the
    UAV keeps its margin and still reaches its goal."""
    base = {
        "sim": {"dt": 0.01, "t_max": 15, "tol": 0.05, "engine": "numpy", "collision": "record"},
        "uavs": {"start": [[0.0, -2.0]], "radius": 0.2, "v_max": 4.0, "a_max": 8.0},
        "formation": {"goal": [0.0, 8.0]},
        "obstacles": [{"circle": {"center": [0.3, 14.0], "radius": 1.0},
                       "motion": {"velocity": [0.0, -3.0]}}],
        "planner": {"name": "apf", "k_att0": 2, "k_rep": 0,
                    "controller": {"s": "sat", "phi": "linear"}},
    }  # fmt: skip
    hit = simulate(scenario_from_dict(base))
    assert hit.collisions > 0
    safe = simulate(scenario_from_dict({**base, "planner": {**base["planner"], "safety": {}}}))
    assert safe.collisions == 0 and safe.reached and not safe.events
    assert safe.min_obstacle_clearance >= 0.2 + 0.05 - 1e-6


def test_squeezed_between_two_closing_circles_the_uav_brakes_and_the_event_is_recorded():
    sc = scenario_from_dict(
        {
            "sim": {"dt": 0.01, "t_max": 1, "tol": 1e-6, "engine": "numpy",
                    "collision": "record"},
            "uavs": {"start": [[0.0, 0.0]], "radius": 0.2, "v_max": 4.0},
            "formation": {"goal": [0.0, 5.0]},
            "obstacles": [
                {"circle": {"center": [-1.5, 0.0], "radius": 1.0}, "motion": {"velocity": [2, 0]}},
                {"circle": {"center": [1.5, 0.0], "radius": 1.0}, "motion": {"velocity": [-2, 0]}},
            ],
            "planner": {"name": "apf", "k_rep": 0, "safety": {"gamma": 10, "margin": 0.05}},
        }
    )  # fmt: skip
    f = SafetyFilter(sc)
    u = f.filter(0.1, np.array([[0.0, 0.0]]), np.array([[0.0, 3.0]]))
    assert np.array_equal(u, np.zeros((1, 2))) and f.infeasible[0]
    assert f.events == [{"kind": "safety_infeasible", "uav": 1, "t": 0.1}]
    f.filter(0.11, np.array([[0.0, 0.0]]), np.array([[0.0, 3.0]]))
    assert len(f.events) == 1  # one event per stretch, not per step


def test_gamma_times_dt_over_one_is_refused():
    with pytest.raises(ScenarioError, match=r"planner.safety.gamma: gamma \* sim.dt = 2"):
        _scenario([[0.0, 0.0]], safety={"gamma": 200})


def test_with_a_max_the_filter_chooses_a_velocity_the_vehicle_can_fly_and_spends_it_braking():
    """A UAV drifting at 1.1 m/s toward a wall 0.3 m beyond its margin, asked to turn north at
    4 m/s: each step's command is within a_max dt of the velocity flown (so the vehicle flies
    it), and the body never closes the margin. Following the command as the vehicle does, the
    turn alone would carry it in."""
    sc = scenario_from_dict(
        {
            "sim": {"dt": 0.01, "engine": "numpy"},
            "uavs": {"start": [[0.45, 0.0]], "radius": 0.2, "v_max": 4.0, "a_max": 8.0},
            "formation": {"goal": [0.0, 20.0]},
            "obstacles": [{"box": {"min": [1.0, -50.0], "max": [2.0, 50.0]}}],
            "planner": {"name": "apf", "safety": {"margin": 0.05}},
        }
    )
    f = SafetyFilter(sc)
    X, V = sc.start.copy(), np.array([[1.1, -1.5]])
    gaps = []
    f.V = V.copy()  # drifting already
    for k in range(60):
        u = f.filter(k * 0.01, X, np.array([[0.0, 4.0]]))
        assert np.linalg.norm(u - V) <= 8.0 * 0.01 + 1e-12
        V = u
        X = X + 0.01 * V
        gaps.append(1.0 - X[0, 0] - 0.2)
    assert min(gaps) >= 0.05 - 1e-9 and not f.events
    assert V[0, 1] > 0  # and it turned north meanwhile
    # the vehicle left to follow the command: the same budget, split between the turn and the
    # braking, lets the body cross the margin
    X, V = sc.start.copy(), np.array([[1.1, -1.5]])
    for _ in range(60):
        V = V + limit_norm(np.array([[0.0, 4.0]]) - V, np.array([0.08]))
        X = X + 0.01 * V
        if 1.0 - X[0, 0] - 0.2 < 0.05:
            break
    assert 1.0 - X[0, 0] - 0.2 < 0.05


def test_no_shipped_scenario_leans_on_the_guard_and_the_papers_fly_unfiltered():
    """The step guard is off in every shipped scenario and world family; the paper's files pin
    the filter off, the families and compare turn it on."""
    from conftest import SCENARIOS
    from swarmfield.model.scenario import load_scenario
    from swarmfield.studies import compare, traps, worlds

    for path in sorted(SCENARIOS.glob("*.yaml")):
        sc = load_scenario(path)
        assert sc.sim.min_clearance is None, path.name
        if path.name.startswith("paper-"):
            assert sc.planner.safety is None, path.name
    for family in ("forest", "forest3d", "corridor", "polygons", "moving"):
        data = worlds.generate(family, 0, 0)
        assert "min_clearance" not in data["sim"] and data["planner"]["safety"] == {}
    assert "min_clearance" not in traps.BASE["sim"] and traps.BASE["planner"]["safety"] is None
    assert "planner.safety={}" in compare.COMMON


@pytest.mark.parametrize("a_max", [None, 8.0])
def test_an_obstacle_beyond_the_reach_cannot_bind_and_one_inside_can(a_max):
    """The obstacles' reach is where a barrier starts to bind: an obstacle just beyond it
    leaves every velocity of the speed bound allowed (so leaving it out changes nothing), one
    just inside forbids flying straight at it at the bound."""
    extra = {} if a_max is None else {"a_max": a_max}
    sc = _scenario([[0.0, 0.0]], radius=0.2, v_max=4.0, **extra)
    f = SafetyFilter(sc)
    reach, apart = f._reach(np.zeros((1, 2)), 0.0)
    assert apart > reach > f.margin + 0.2
    for rho, binds in ((reach * (1 + 1e-6), False), (reach * (1 - 1e-3), True)):
        h = rho - 0.2 - f.margin
        bound = float(f._rate(np.array([h]), None if a_max is None else np.array([a_max]))[0])
        # the barrier -n . u <= bound with n pointing from the obstacle to the UAV: flying
        # straight at the obstacle at v_max is -n . u = v_max
        assert (4.0 > bound) == binds
