"""The escape from local minima (section 3.3): direction rule, rotation, escape geometry,
detection, the 4.3 traps, generated traps and determinism."""

from __future__ import annotations

import numpy as np
import pytest

from swarmfield.engine.simulate import simulate
from swarmfield.method.escape import StallDetector, angle_between, rotation_basis, rotation_sense
from swarmfield.model.scenario import apply_overrides, load_scenario, scenario_from_dict
from swarmfield.studies.reproduce import scenario_path
from swarmfield.studies.rows import bench_table
from swarmfield.studies.traps import run_bench, trap_world

#: Field gains of the metre-and-second worlds below (those of ``examples/custom_scenario.py``).
METRE_FIELD = {"k_att0": 2, "k_rep": 20, "rho0": 3, "h": 2, "tau": 4}


def polar(deg: float, r: float = 1.0) -> np.ndarray:
    a = np.radians(deg)
    return np.array([[r * np.cos(a), r * np.sin(a)]])


@pytest.mark.parametrize(
    ("att", "rep", "sense"),
    [
        (0, 170, -1),  # F_rep above -F_att: the short way to F_att is clockwise (Fig. 9)
        (0, 190, +1),  # below: counter-clockwise
        (90, 260, -1),
        (90, 280, +1),
        (-170, 0, -1),  # F_att near -pi: no wrap-around trouble
        (170, -5, +1),
    ],
)
def test_direction_rule_on_hand_built_pairs(att, rep, sense):
    assert rotation_sense(polar(att), polar(rep, 2.0))[0] == sense


def test_cross_rule_turns_the_short_way_and_the_literal_angle_rule_wraps(rng):
    att = rng.normal(size=(500, 2))
    rep = rng.normal(size=(500, 2))
    sense = rotation_sense(att, rep, "cross")
    # Geometric truth: the signed angle from F_rep to F_att, in (-pi, pi].
    turn = np.angle((att[:, 0] + 1j * att[:, 1]) / (rep[:, 0] + 1j * rep[:, 1]))
    np.testing.assert_array_equal(sense, np.sign(turn))
    # The paper's literal test compares polar angles; it disagrees where they straddle +-pi:
    f_att = polar(179.0)
    f_rep = f_att - polar(181.0)  # F_att - F_rep at -179 degrees
    assert rotation_sense(f_att, f_rep, "cross")[0] == +1
    assert rotation_sense(f_att, f_rep, "angles")[0] == -1


@pytest.mark.parametrize("sense_deg", [170, 190])
def test_rotation_matches_eq22_and_keeps_the_magnitude(sense_deg):
    f_att, f_rep = polar(0), polar(sense_deg, 3.0)
    a, b, sense = rotation_basis(f_att, f_rep)
    for theta in np.linspace(0, 2 * np.pi, 13):
        c, s = np.cos(theta), np.sin(theta)
        if sense[0] < 0:  # clockwise matrix of eq. 22
            R = np.array([[c, s], [-s, c]])
        else:
            R = np.array([[c, -s], [s, c]])
        f_e = 3.0 * (np.cos(theta) * a[0] + np.sin(theta) * b[0])
        np.testing.assert_allclose(f_e, R @ f_rep[0], atol=1e-12)
        assert np.linalg.norm(f_e) == pytest.approx(3.0)


def test_3d_rotation_stays_in_the_plane_of_the_forces(rng):
    f_att, f_rep = rng.normal(size=(20, 3)), rng.normal(size=(20, 3))
    a, b, _ = rotation_basis(f_att, f_rep)
    np.testing.assert_allclose(np.einsum("pd,pd->p", a, b), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(b, axis=1), 1.0)
    normal = np.cross(f_att, f_rep)
    np.testing.assert_allclose(np.einsum("pd,pd->p", b, normal), 0.0, atol=1e-9)
    theta_c = angle_between(f_rep, f_att)
    turned = np.cos(theta_c)[:, None] * a + np.sin(theta_c)[:, None] * b
    unit_att = f_att / np.linalg.norm(f_att, axis=1, keepdims=True)
    np.testing.assert_allclose(turned, unit_att, atol=1e-9)


def test_escape_angle_geometry():
    r = np.array([[1.0, 0.0], [0.0, 2.0], [-1.0, 0.0], [0.0, 0.0]])
    f_e0 = np.array([[1.0, 0.0]] * 4)
    np.testing.assert_allclose(angle_between(r, f_e0), [0, np.pi / 2, np.pi, 0])


@pytest.fixture(scope="module")
def paper_traps():
    runs = {}
    for trap in ("left-open", "bottom-open"):
        for planner in ("apf", "dsa-aapf"):
            sets = [f"planner.name={planner}"] + (["sim.t_max=1.0"] if planner == "apf" else [])
            sc = load_scenario(scenario_path(f"paper-4.3-{trap}.yaml"), sets)
            runs[trap, planner] = simulate(sc)
    return runs


@pytest.mark.parametrize("trap", ["left-open", "bottom-open"])
def test_paper_traps_hold_apf_and_dsa_aapf_escapes_without_collisions(paper_traps, trap):
    assert paper_traps[trap, "apf"].status.value == "stalled"
    r = paper_traps[trap, "dsa-aapf"]
    assert r.status.value == "goal_reached" and r.collisions == 0
    summary = r.summary()
    assert summary["escapes"] >= 1
    first = r.events[0]
    assert first["uav"] == 1 and first["outcome"] == "escaped"
    assert first["direction"] in ("cw", "ccw") and first["t_end"] > first["t_start"]
    # Detection fired inside the U, not on the way to it.
    lo, hi = r.scenario.world.bounds()
    assert np.all(np.array(first["trap"]) > lo) and np.all(np.array(first["trap"]) < hi)


def test_detection_on_a_plain_pass_fires_only_for_the_head_on_stall():
    """4.1: the followers slow down round the obstacle and are never taken for trapped; the
    leader, flying head-on at it, stalls in front of it (the paper's Fig. 3, case 1) and one
    short escape takes it round, no slower than aapf's consensus pull does."""
    path = scenario_path("paper-4.1-group3.yaml")
    r = simulate(load_scenario(path, ["planner.name=dsa-aapf"]))
    plain = simulate(load_scenario(path))
    assert r.status.value == "goal_reached" and r.t_end <= plain.t_end
    assert [e["uav"] for e in r.events] == [1]
    (e,) = r.events
    assert e["outcome"] == "escaped" and e["path"] < 5.0
    x, y = e["trap"]
    assert 23.0 < x < 24.5 and abs(y - 11.0) < 0.5


def test_literal_paper_escape_does_not_get_out():
    """Section 3.3 read literally (one controller step per iteration, rotations up to
    theta_c - pi/c, the angle test alone, energy = U): the UAV circles near the trap, passes
    the angle test and falls back (docs/escape.md)."""
    literal = [
        "planner.escape.step_mode=controller",
        "planner.escape.max_rotation=null",
        "planner.escape.escape_test=angle",
        "planner.escape.energy=total",
        "planner.escape.slide=false",
        "planner.escape.with_repulsion=false",
        "planner.escape.min_distance=0",
        "sim.t_max=1.0",
    ]
    r = simulate(load_scenario(scenario_path("paper-4.3-left-open.yaml"), literal))
    assert r.status.value == "stalled"
    assert r.summary()["escapes"] >= 2  # it "escaped" and was trapped again


def test_escape_time_does_not_depend_on_the_time_step():
    """An escaping UAV flies through the controller, so halving dt moves t_end by < 5 %."""
    path = scenario_path("paper-4.3-left-open.yaml")
    coarse = simulate(load_scenario(path, ["sim.dt=2e-4"]))
    fine = simulate(load_scenario(path, ["sim.dt=1e-4"]))
    assert coarse.reached and fine.reached and coarse.events and fine.events
    assert coarse.t_end == pytest.approx(fine.t_end, rel=0.05)
    # Escaping UAVs fly no faster than the UAVs do outside escapes (no jumps).
    escaping, elsewhere = _escape_speeds(fine)
    assert escaping <= elsewhere


def test_paper_traps_escape_on_short_arcs(paper_traps):
    """4.3: the leader's path is at most 1.7 times the shortest obstacle-free one and t_end
    within 25 % of the paper's, on both traps (1.55 / 1.47 and -14 % / +8 % today)."""
    for trap, published in (("left-open", 0.355), ("bottom-open", 0.466)):
        s = paper_traps[trap, "dsa-aapf"].summary()
        assert s["path_ratio"][0] <= 1.7, trap
        assert abs(s["t_end"] / published - 1) <= 0.25, trap


def test_followers_follow_the_leaders_trail_instead_of_looping_round_the_trap(paper_traps):
    """4.3 bottom-open: while the leader is in the U the followers' slots lie in or behind its
    walls. Aimed at their slots (``follow: slot``), followers are caught outside the U and
    escape on their own; following the leader's trail while the slot is hidden, none has to."""
    trail = paper_traps["bottom-open", "dsa-aapf"]
    assert trail.reached and {e["uav"] for e in trail.events} == {1}
    path = scenario_path("paper-4.3-bottom-open.yaml")
    slot = simulate(load_scenario(path, ["planner.escape.follow=slot"]))
    assert {e["uav"] for e in slot.events} - {1}  # followers escaped on their own
    assert trail.t_end < slot.t_end


def test_a_follower_whose_slot_is_hidden_aims_at_the_newest_trail_point_it_sees():
    """A box between a follower at (0, -5) and its slot X_1 - D_2 = (0, -0.5): of the leader's
    trail (-3, -5), (-3, 0), (0, 0) the follower sees the first two past the box's corner, so
    it aims at (-3, 0); its link is cut meanwhile; once the slot is in sight, the slot again."""
    from swarmfield.method.planners import make_planner

    data = {
        "name": "box",
        "uavs": {"start": [[0, 0], [0, -5]]},
        "formation": {"goal": [10, 0], "offsets": [[0, 0], [0, 0.5]], "edges": [[1, 2]]},
        "obstacles": [{"box": {"min": [-1, -3], "max": [1, -1]}}],
        "planner": {"name": "dsa-aapf"},
    }
    planner = make_planner(scenario_from_dict(data), np.random.default_rng(0))
    escape = planner.escape
    escape.trail.clear()
    escape.trail.extend(np.array(p, dtype=float) for p in ([-3, -5], [-3, 0], [0, 0]))
    X = np.array([[0.0, 0.0], [0.0, -5.0]])
    escape._track(X)  # the stall detector's count is 0: a window boundary
    assert escape.following.tolist() == [False, True]
    np.testing.assert_array_equal(planner.targets(X), [[10.0, 0.0], [-3.0, 0.0]])
    assert escape.suspended(X).tolist() == [True]
    X[1] = [2.0, 0.5]  # the slot (0, -0.5) is in sight over the box
    escape._track(X)
    assert not escape.following.any() and escape.suspended(X) is None
    np.testing.assert_array_equal(planner.targets(X), planner.formation.targets(X))


def _flat_wall(extra: list[str]) -> object:
    """One UAV flying head-on at the flat face of a 6-unit wall, its goal behind it."""
    data = {
        "name": "flat-wall",
        "sim": {"dt": 1e-3, "t_max": 5, "tol": 0.05, "min_clearance": 0.05},
        "uavs": {"start": [[0, 0]], "gamma": 1},
        "formation": {"goal": [14, 0]},
        "obstacles": [{"box": {"min": [6, -3], "max": [7, 3]}}],
        "planner": {"name": "dsa-aapf", **METRE_FIELD, "controller": {"s": "sat", "phi": "linear"}},
    }
    return simulate(scenario_from_dict(apply_overrides(data, extra)))


@pytest.mark.parametrize("detection", ["stall", "lookahead"])
def test_an_escape_from_a_flat_wall_starts_sideways(detection):
    """Head-on at a flat face the repulsion points straight back: an arc starting along it
    flies away from the wall and round (path ratio 1.81 stalled at the face, 1.84 looking
    ahead); starting turned, the shortest traced start (90 degrees at the face: the UAV slides
    along it), the path is 1.24 / 1.42."""
    sets = [f"planner.escape.detection={detection}"]
    turned = _flat_wall(sets)
    back = _flat_wall([*sets, "planner.escape.start_turns=[0]"])
    for r in (turned, back):
        assert r.reached and r.collisions == 0 and len(r.events) == 1
    assert turned.events[0]["start_turn"] > 0.0 and back.events[0]["start_turn"] == 0.0
    if detection == "stall":
        assert turned.events[0]["start_turn"] == 90.0
    ratio = turned.summary()["path_ratio"][0]
    assert ratio < 1.5 and ratio < back.summary()["path_ratio"][0] - 0.3
    assert turned.t_end < back.t_end


def test_stall_window_follows_the_scale_of_the_run():
    """0.01 s at the paper's steps, 20 steps at coarse ones, and with a speed limit the time
    to fly ten stall distances at the lowest v_max; a set window is kept."""
    from swarmfield.model.sections import EscapeSpec

    spec = EscapeSpec()
    assert spec.stall_window(1e-4, None) == 0.01
    assert spec.stall_window(0.01, None) == pytest.approx(0.2)
    assert spec.stall_window(0.01, np.array([8.0, 4.0])) == pytest.approx(10 * 0.1 / 4)
    assert EscapeSpec(window=0.05).stall_window(0.01, np.array([4.0])) == 0.05


def test_a_uav_flying_steadily_at_its_speed_limit_is_never_taken_as_trapped():
    """4 m/s at dt = 0.01 past a circle: 0.04 per step. A 0.01 s window (one step) takes a
    step in the zone for a stall and starts an escape the UAV does not need (20, all failed,
    while escapes had to fly min_distance = 1.5 before ending); the derived window none."""
    data = {
        "name": "pass",
        "sim": {"dt": 0.01, "t_max": 20, "tol": 0.05},
        "uavs": {"start": [[0, 0]], "gamma": 1, "v_max": 4},
        "formation": {"goal": [20, 0]},
        "obstacles": [{"circle": {"center": [10, 2.5], "radius": 1}}],
        "planner": {"name": "dsa-aapf", **METRE_FIELD},
    }
    r = simulate(scenario_from_dict(data))
    assert r.reached and r.events == []
    short = simulate(scenario_from_dict(apply_overrides(data, ["planner.escape.window=0.01"])))
    assert short.events


def _escape_speeds(r) -> tuple[float, float]:
    """The highest speed of any UAV while it escapes, and while it does not."""
    speed = np.linalg.norm(r.u, axis=2)
    escaping = np.zeros(speed.shape, dtype=bool)
    for e in r.events:
        escaping[(r.t >= e["t_start"]) & (r.t <= e["t_end"]), e["uav"] - 1] = True
    assert escaping.any()
    return float(speed[escaping].max()), float(speed[~escaping].max())


def test_a_look_ahead_escape_flies_at_the_speeds_of_the_run():
    """Trap world 12 of seed 0: the look-ahead predicts the stall next to a wall, where the
    repulsion is huge; taken as the escape's magnitude it flew the leader at 82,000 units/s
    (16 times the run's top speed elsewhere). The magnitude is the pull where the UAV is."""
    _, data = trap_world(0, 12)
    r = simulate(scenario_from_dict(data))
    assert r.reached and r.events[0]["uav"] == 1
    escaping, elsewhere = _escape_speeds(r)
    assert escaping <= elsewhere


def test_lookahead_detection_turns_the_leader_away_before_the_trap():
    """detection: lookahead: the leader's escape starts at the mouth of the U, before it has
    flown in (the stall detection catches it against the closed end, x > 7)."""
    path = scenario_path("paper-4.3-left-open.yaml")
    r = simulate(load_scenario(path, ["planner.escape.detection=lookahead"]))
    assert r.reached and r.collisions == 0
    first = r.events[0]
    assert first["uav"] == 1 and first["outcome"] == "escaped"
    assert first["trap"][0] < 4.5  # the opening is at x = 3.5
    stall = simulate(load_scenario(path))
    assert stall.events[0]["trap"][0] > 7.0


def test_3d_cup_escapes():
    path = scenario_path("example-3d-trap.yaml")
    assert simulate(load_scenario(path, ["planner.name=aapf", "sim.t_max=0.6"])).status.value == (
        "stalled"
    )
    r = simulate(load_scenario(path))
    assert r.status.value == "goal_reached" and r.collisions == 0
    assert r.events and r.events[0]["direction"] == "plane"


def test_same_u_drawn_three_ways_is_escaped():
    for construction in ("circles", "rectangles", "polygon"):
        index = next(i for i in range(100) if trap_world(7, i)[0].construction == construction)
        spec, data = trap_world(7, index)
        r = simulate(scenario_from_dict(data))
        assert r.collisions == 0, spec
        assert r.status.value == "goal_reached", spec


@pytest.mark.parametrize("keeper", ["sim.min_clearance=0.05", "planner.safety={}"])
def test_no_wall_is_crossed_whatever_the_gain(keeper):
    """Gains 30 times the paper's: without help they carry a UAV into a wall; the simulator's
    guard (a device no vehicle has) or the planner's own safety filter keeps every UAV out."""
    path = scenario_path("paper-4.3-left-open.yaml")
    strong = ["uavs.gamma=[30, 90, 150, 90, 90]", "sim.t_max=0.5"]
    assert simulate(load_scenario(path, strong)).collisions > 0
    r = simulate(load_scenario(path, [*strong, keeper]))
    assert r.collisions == 0 and r.min_obstacle_clearance > 0


def test_generated_traps_on_a_fixed_set():
    """The first 10 worlds of seed 0, not a chosen handful: every one escaped without a
    collision, on paths within the bounds these worlds give today (leader path_ratio median
    1.48, p90 1.52; the worst UAV's median 1.85; before the look-ahead, start turns and
    trail 1.80, 1.92 and 2.65)."""
    rows = list(run_bench(["apf", "dsa-aapf"], 10, seed=0, jobs=1))
    table = {t["planner"]: t for t in bench_table(rows)}
    dsa = table["dsa-aapf"]
    assert dsa["success_rate"] == 1.0 and dsa["collisions"] == 0
    assert dsa["ratio_median"] < 1.6 and dsa["ratio_p90"] < 1.7
    assert dsa["worst_ratio_median"] < 2.1
    assert table["apf"]["success_rate"] <= 0.2
    leader = [r["leader_path_ratio"] for r in rows if r["planner"] == "dsa-aapf"]
    assert min(leader) >= 1.0  # no path is shorter than the shortest one


def test_generated_worlds_are_reproducible():
    assert trap_world(3, 5) == trap_world(3, 5)
    assert trap_world(3, 5)[1] != trap_world(3, 6)[1]


def test_escapes_are_deterministic_for_a_seed_and_depend_on_it():
    path = scenario_path("paper-4.3-bottom-open.yaml")
    a = simulate(load_scenario(path, ["sim.t_max=0.3"]))
    b = simulate(load_scenario(path, ["sim.t_max=0.3"]))
    c = simulate(load_scenario(path, ["sim.t_max=0.3", "seed=1"]))
    np.testing.assert_array_equal(a.X, b.X)
    assert a.events == b.events
    assert not np.array_equal(a.X, c.X)


def test_escape_settings_are_validated():
    data = load_scenario(scenario_path("paper-4.3-left-open.yaml")).model_dump(mode="json")
    with pytest.raises(
        ValueError, match=r"planner\.escape: unknown key 'betta' \(did you mean 'beta'"
    ):
        scenario_from_dict(apply_overrides(data, ["planner.escape.betta=0.9"]))
    with pytest.raises(ValueError, match=r"planner\.escape\.c: Input should be greater than 1"):
        scenario_from_dict(apply_overrides(data, ["planner.escape.c=0.5"]))
    with pytest.raises(ValueError, match=r"start_turns\[1\]: Input should be less than or equal"):
        scenario_from_dict(apply_overrides(data, ["planner.escape.start_turns=[0, 200]"]))
    with pytest.raises(ValueError, match=r"planner\.escape\.follow: Input should be 'slot' or"):
        scenario_from_dict(apply_overrides(data, ["planner.escape.follow=leader"]))


def _stall_reference(history: list[np.ndarray], size: int) -> np.ndarray:
    """The window's movement recomputed from scratch: twice the distance between the means of
    the older and the newer half of the last ``size`` positions (``nan`` until there are)."""
    if len(history) < size:
        return np.full(history[-1].shape[0], np.nan)
    window = np.array(history[-size:])
    half = size // 2
    return 2.0 * np.linalg.norm(window[half:].mean(axis=0) - window[:half].mean(axis=0), axis=1)


def test_stall_detector_matches_recomputing_the_window_every_step(rng):
    n, d, window = 4, 2, 10
    detector = StallDetector(n, d, window)
    seen: list[list[np.ndarray]] = [[] for _ in range(n)]  # per UAV, positions since forget
    X = np.zeros((n, d))
    for step in range(500):
        X = X + rng.normal(size=(n, d)) + 0.05
        got = detector.push(X)
        for i in range(n):
            seen[i].append(X[i : i + 1])
            want = _stall_reference(seen[i], window)
            np.testing.assert_allclose(got[i], want[0], rtol=1e-9, atol=1e-9)
        if step % 37 == 36:  # forget two UAVs now and then
            detector.forget(np.array([1, 3]))
            seen[1], seen[3] = [], []
