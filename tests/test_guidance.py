"""Guidance (``planner.guidance``): routes against hand-computed shortest paths, the replan when
a moving obstacle blocks the route, a column through a gap narrower than the formation, and
the compiled engine equal to the numpy loop."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import SCENARIOS
from swarmfield.engine.loop import simulate_numpy
from swarmfield.method import guidance
from swarmfield.model.geometry import Circles, World
from swarmfield.model.routes import grid_route, route
from swarmfield.model.scenario import load_scenario, scenario_from_dict
from swarmfield.studies import compare, worlds


def _length(P: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(P, axis=0), axis=1).sum())


def _scenario(obstacles, start, offsets, goal, t_max=30.0, **planner):
    """Metre-scale UAVs (bodies 0.2 m, 4 m/s, 8 m/s^2), the families' field, safety and
    guidance on."""
    n = len(start)
    edges = [[1, j] for j in range(2, n + 1)]
    return scenario_from_dict(
        {
            "sim": {"dt": 0.01, "t_max": t_max, "tol": 0.05},
            "uavs": {"start": start, "gamma": 1, "radius": 0.2, "v_max": 4, "a_max": 8},
            "formation": {"goal": goal, "offsets": offsets, "edges": edges},
            "obstacles": obstacles,
            "planner": {
                **worlds.BASE["planner"],
                "separation": {"radius": 0.6, "gain": 2},
                "guidance": {},
                **planner,
            },
        }
    )


def test_route_round_a_wall_of_circles_is_the_hand_computed_shortest_path():
    """A wall of five overlapping circles (radius 0.6 at x = 0, y = -2 ... 2) between (-4, 0)
    and (4, 0): the shortest way goes round an end circle, grown by the margin to r: the two
    tangents from the end points (distance d from its centre) and the arc between their
    touching points, 2 sqrt(d^2 - r^2) + r (2 pi - 2 atan(4 / 2) - 2 acos(r / d)); the
    circumscribed 32-gons make the route at most 0.5 % longer."""
    centres = np.array([[0.0, y] for y in (-2, -1, 0, 1, 2)])
    world = World([Circles(centres, np.full(5, 0.6))], dim=2)
    start, goal, margin = np.array([-4.0, 0.0]), np.array([4.0, 0.0]), 0.3
    r, d = 0.9, np.hypot(4.0, 2.0)
    arc = 2 * np.pi - 2 * np.arctan2(4, 2) - 2 * np.arccos(r / d)
    exact = 2 * np.sqrt(d * d - r * r) + r * arc
    P = route(world, start, goal, margin)
    assert P is not None
    np.testing.assert_array_equal(P[0], start)
    np.testing.assert_array_equal(P[-1], goal)
    assert exact <= _length(P) <= exact * 1.005
    # every leg keeps the margin (less the polygons' rounding)
    assert world.segments_clear(P[:-1], P[1:], margin - 1e-6).all()
    # the guide plans the same route for one UAV (body 0.2 + guidance margin 0.1)
    sc = _scenario([{"circle": {"center": list(c), "radius": 0.6}} for c in centres],
                   [[-4.0, 0.0]], [[0.0, 0.0]], [4.0, 0.0])  # fmt: skip
    planned = guidance.plan(sc, 0.0, sc.start[0], 0)
    assert planned is not None and planned.length == pytest.approx(_length(P), rel=1e-12)
    assert planned.sections.shape == (0, 2)


def test_grid_route_round_a_sphere_is_a_short_clear_path():
    """3D: round a unit sphere between (-4, 0, 0) and (4, 0, 0), the grid search's route is
    obstacle-free, never shorter than the tangent-arc-tangent shortest path round the sphere
    grown by the margin, and within 4 % of it."""
    world = World([Circles(np.zeros((1, 3)), np.array([1.0]))], dim=3)
    margin = 0.05
    P = grid_route(world, np.array([-4.0, 0, 0]), np.array([4.0, 0, 0]), margin)
    assert P is not None
    r, d = 1.0 + margin, 4.0
    exact = 2 * np.sqrt(d * d - r * r) + r * (np.pi - 2 * np.arccos(r / d))
    assert world.segments_clear(P[:-1], P[1:], margin - 1e-9).all()
    assert exact <= _length(P) <= 1.04 * exact


def test_no_route_leaves_the_formation_to_the_field():
    """A goal walled in on every side: no route, one ``route`` event with no length, and the
    targets are the formation's (the paper's escape remains)."""
    ring = [{"circle": {"center": [10 + 3 * np.cos(a), 3 * np.sin(a)], "radius": 0.8}}
            for a in np.linspace(0, 2 * np.pi, 13)[:-1]]  # fmt: skip
    sc = _scenario(ring, [[0.0, 0.0]], [[0.0, 0.0]], [10.0, 0.0], t_max=1.0)
    result = simulate_numpy(sc)
    routes = [e for e in result.events if e["kind"] == "route"]
    assert routes == [{"kind": "route", "uav": 0, "t": 0.0, "why": "start", "length": None,
                       "columns": None}]  # fmt: skip
    np.testing.assert_array_equal(result.goals[:, 0], np.tile([10.0, 0.0], (len(result.t), 1)))


def _gap_world():
    """A wall across x = 10 with a 1.5 m gap at y = 0, and a three-UAV line abreast 3 m wide
    flying through it from x = 0 to x = 20."""
    wall = [
        {"box": {"min": [9.5, -10.0], "max": [10.5, -0.75]}},
        {"box": {"min": [9.5, 0.75], "max": [10.5, 10.0]}},
    ]
    return _scenario(wall, [[0.0, 0.0], [0.0, -1.5], [0.0, 1.5]],
                     [[0.0, 0.0], [0.0, 1.5], [0.0, -1.5]], [20.0, 0.0])  # fmt: skip


def test_column_through_a_gap_narrower_than_the_formation():
    """The formation does not fit the gap: the route is the straight line through it with one
    column section; while the leader is in the gap the followers' targets are the route points
    one and two spacings behind its progress (on the line y = 0, behind it); after it they are
    their slots again, the formation re-forms at the goal, and nothing is touched."""
    sc = _gap_world()
    result = simulate_numpy(sc)
    assert result.reached, result.message
    assert (result.collisions, result.uav_collisions) == (0, 0)
    assert result.min_obstacle_clearance > 0.2
    (start,) = [e for e in result.events if e["kind"] == "route"]
    assert start["why"] == "start" and start["length"] == pytest.approx(20.0)
    assert start["columns"] == 1
    X, goals = result.X, result.goals
    in_gap = (X[:, 0, 0] > 9.5) & (X[:, 0, 0] < 10.5)
    assert in_gap.any()
    spacing = guidance.settings(sc)[guidance.SPACING]
    for f in np.flatnonzero(in_gap):
        np.testing.assert_allclose(goals[f, 1:, 1], 0.0, atol=1e-9)
        behind = goals[f, 0, 0] - sc.planner.guidance.lookahead - goals[f, 1:, 0]
        np.testing.assert_allclose(np.sort(behind), [spacing, 2 * spacing], atol=1e-9)
    # every follower passes the gap near its middle, one after another
    for i in (1, 2):
        at_wall = np.abs(X[:, i, 0] - 10.0) < 0.5
        assert np.abs(X[at_wall, i, 1]).max() < 0.75 - 0.2
    last = X[-1]
    np.testing.assert_allclose(last[1:], last[0] - sc.formation_model.offsets[1:], atol=0.05)
    summary = result.summary()
    assert summary["reformation_time"] is not None


def test_replan_when_a_moving_obstacle_blocks_the_route():
    """example-moving's falling circle crosses a lone UAV's straight route: the guide plans
    again round it (``blocked`` events, at least one), the UAV reaches the goal untouched."""
    data = load_scenario(SCENARIOS / "example-moving.yaml")
    sc = _scenario([{"circle": {"center": [15, 12], "radius": 1.5},
                     "motion": {"velocity": [0, -3]}}],
                   [[0.0, 0.0]], [[0.0, 0.0]], [30.0, 0.0])  # fmt: skip
    assert data.world.moving
    result = simulate_numpy(sc)
    assert result.reached and (result.collisions, result.uav_collisions) == (0, 0)
    whys = [e["why"] for e in result.events if e["kind"] == "route"]
    assert whys[0] == "start" and "blocked" in whys
    # the first replan comes when the falling circle reaches the first route (the straight
    # line y = 0) within a body radius, not before
    first = next(e for e in result.events if e.get("why") == "blocked")
    centre_y = 12.0 - 3.0 * first["t"]
    assert 1.5 + 0.2 - 3.0 * sc.sim.dt * 2 <= centre_y < 1.5 + 0.2
    assert result.min_obstacle_clearance > 0.2


def test_guidance_is_on_in_the_families_and_compare_and_off_in_the_papers_files():
    for path in sorted(SCENARIOS.glob("paper-*.yaml")):
        assert load_scenario(path).planner.guidance is None, path.name
    for family in ("forest", "forest3d", "corridor", "polygons", "moving"):
        assert worlds.generate(family, 0, 0)["planner"]["guidance"] == {}
    assert "planner.guidance={}" in compare.COMMON


numba = pytest.importorskip("numba", reason="the compiled engine needs numba (extra 'fast')")


@pytest.mark.parametrize(
    ("family", "params", "index"),
    [
        ("corridor", {"walls": 2, "gap": 2.5, "shape": "grid", "uavs": 6}, 1),
        ("moving", {}, 0),
        ("forest3d", {"density": 2}, 0),
    ],
)
def test_the_compiled_engine_guides_as_numpy(family, params, index):
    """Guided family worlds (columns through gaps; replans round moving circles; 3D routes)
    give the numpy trajectory to 1e-9 over their first 6 s and the same route events; over
    the whole run, the same stop at the same step. (The safety filter's barriers differ from
    numpy's in the last bit now and then, and a run that lasts 20 s grows such a difference
    tenfold every 2.5 s or so: without the filter the two engines agree to the bit.)"""
    from test_compiled import assert_same_run

    from swarmfield.engine.compiled.loop import simulate_compiled

    data = worlds.generate(family, 7, index, params)
    whole = scenario_from_dict(data)
    fast, spec = simulate_compiled(whole), simulate_numpy(whole)
    assert (fast.status, fast.steps, fast.collisions) == (spec.status, spec.steps, spec.collisions)
    assert [(e["why"], e["t"]) for e in fast.events if e["kind"] == "route"] == [
        (e["why"], e["t"]) for e in spec.events if e["kind"] == "route"
    ]
    assert any(e["kind"] == "route" for e in spec.events)
    data["sim"]["t_max"] = 6.0
    fast, spec = assert_same_run(scenario_from_dict(data))
    assert len(fast.events) == len(spec.events)
    for mine, theirs in zip(fast.events, spec.events, strict=True):
        assert mine.keys() == theirs.keys()
        for key, value in theirs.items():
            assert mine[key] == (pytest.approx(value, abs=1e-9) if isinstance(value, float)
                                 else value)  # fmt: skip


@pytest.mark.parametrize("dt", [0.01, 0.0025])
def test_cruise_flies_at_v_max_and_brakes_within_a_max(dt):
    """``controller.mode: cruise`` on one UAV in the open, 20 m to its goal: it accelerates at
    ``a_max`` to ``v_max``, cruises, and brakes on ``sqrt(2 brake a_max rho)`` (a deceleration
    of ``brake a_max``) until ``rho / approach`` takes over, as the vehicle can follow without
    its limit cutting in; the arrival time is the profile's, whatever the step."""
    v, a, brake, approach, tol, far = 4.0, 8.0, 0.5, 0.25, 0.05, 20.0
    sc = _scenario([], [[0.0, 0.0]], [[0.0, 0.0]], [far, 0.0], t_max=10.0, guidance=None,
                   controller={"s": "sat", "phi": "linear", "mode": "cruise"})  # fmt: skip
    sc = scenario_from_dict({**sc.model_dump(mode="json", exclude_none=True),
                             "sim": {"dt": dt, "t_max": 10.0, "tol": tol}})  # fmt: skip
    r = simulate_numpy(sc)
    rho_cruise = v**2 / (2 * brake * a)  # v_max = sqrt(2 brake a rho)
    rho_near = 2 * brake * a * approach**2  # rho / approach = sqrt(2 brake a rho)
    expected = (
        v / a  # up to speed, v^2 / (2 a) metres
        + (far - v**2 / (2 * a) - rho_cruise) / v
        + 2 * (np.sqrt(rho_cruise) - np.sqrt(rho_near)) / np.sqrt(2 * brake * a)
        + approach * np.log(rho_near / tol)
    )
    assert r.reached
    assert r.t_end == pytest.approx(expected, rel=0.02)
    speed = np.linalg.norm(r.u[:, 0], axis=1)
    assert speed.max() <= v + 1e-9
    assert speed.max() >= v - 1e-6  # it does cruise at v_max
    rho = np.linalg.norm(r.X[:, 0] - [far, 0.0], axis=1)
    braking = rho < rho_cruise  # the vehicle flies the braking profile, one step behind
    profile = np.minimum(np.sqrt(2 * brake * a * rho), rho / approach)
    np.testing.assert_allclose(speed[braking], profile[braking], atol=a * dt + 1e-9)
