"""Missions for flight stacks (``swarmfield export``): thinning, geodetic conversion and the
files, read back by real clients (pymavlink's waypoint loader, a JSON schema validator)."""

from __future__ import annotations

import csv
import itertools
import json
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString
from typer.testing import CliRunner

from conftest import DATA, SCENARIOS
from swarmfield.cli import app
from swarmfield.engine.simulate import simulate
from swarmfield.errors import OptionError, SpeedWarning
from swarmfield.export.missions import (
    DO_CHANGE_SPEED,
    NAV_TAKEOFF,
    NAV_WAYPOINT,
    SPEED_MIN,
    Origin,
    Waypoints,
    mission_files,
    resample,
    simplify,
    speed_warning,
    to_enu,
    waypoints,
)
from swarmfield.model.scenario import load_scenario
from swarmfield.studies.reproduce import scenario_path

pytest.importorskip("pymap3d", reason="the missions extra (pymap3d) is not installed")
runner = CliRunner()
ZURICH = Origin(47.397742, 8.545594, 488.0)


#: The paper's trap is paper-scale: about 100 units/s, so metres at --scale 1 are too fast.
PAPER_SCALE = 0.01


@pytest.fixture(scope="module")
def trap_run(tmp_path_factory):
    sc = load_scenario(scenario_path("paper-4.3-left-open.yaml"), ["sim.t_max=0.2"])
    result = simulate(sc)
    folder = tmp_path_factory.mktemp("runs") / "trap"
    result.save(folder)
    return folder, result


def _waypoints(result, **options):
    """`waypoints` of the trap at a metre scale a multirotor flies (no SpeedWarning)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", SpeedWarning)
        return waypoints(result, ZURICH, scale=options.pop("scale", PAPER_SCALE), **options)


@pytest.fixture(scope="module")
def run_3d():
    return simulate(load_scenario(SCENARIOS / "example-3d-trap.yaml", ["sim.t_max=0.1"]))


def _walk(seed: int, k: int, d: int) -> np.ndarray:
    return np.cumsum(np.random.default_rng(seed).normal(size=(k, d)), axis=0)


@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize("tolerance", [0.05, 0.5, 2.0])
def test_simplify_keeps_what_geos_keeps(seed, tolerance):
    points = _walk(seed, 300, 2)
    kept = points[simplify(points, tolerance)]
    geos = np.asarray(LineString(points).simplify(tolerance, preserve_topology=False).coords)
    np.testing.assert_array_equal(kept, geos)


@given(
    seed=st.integers(0, 10_000),
    k=st.integers(2, 200),
    d=st.sampled_from([2, 3]),
    tolerance=st.floats(0.01, 5.0),
)
@settings(max_examples=60, deadline=None)
def test_every_dropped_point_is_within_tolerance_of_the_kept_line(seed, k, d, tolerance):
    points = _walk(seed, k, d)
    kept = simplify(points, tolerance)
    assert kept[0] == 0 and kept[-1] == k - 1 and np.all(np.diff(kept) > 0)
    for a, b in itertools.pairwise(kept):
        p, v = points[a], points[b] - points[a]
        inner = points[a + 1 : b]
        along = np.clip((inner - p) @ v / max(v @ v, 1e-300), 0, 1)
        gap = np.linalg.norm(inner - p - along[:, None] * v, axis=1)
        assert np.all(gap <= tolerance + 1e-12)


def test_a_straight_line_is_two_waypoints():
    line = np.linspace([0, 0, 0], [10, 5, 2], 50)
    np.testing.assert_array_equal(simplify(line, 1e-6), [0, 49])


def test_resample_is_evenly_spaced_along_the_path():
    angle = np.linspace(0, np.pi, 400)
    arc = np.column_stack([np.cos(angle), np.sin(angle)]) * 10  # length 10 pi
    times = np.linspace(0, 2, 400)
    points, t = resample(arc, times, 1.0)
    np.testing.assert_allclose(points[[0, -1]], arc[[0, -1]])
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    assert len(points) == 33  # 0, 1, ..., 31 and the end at 31.4
    np.testing.assert_allclose(steps[:-1], 1.0, rtol=1e-3)  # chords of unit arcs
    assert np.all(np.diff(t) > 0) and t[-1] == pytest.approx(2.0)


def test_origin_parsing_names_the_option():
    assert Origin.parse("47.1, 8.5, 400") == Origin(47.1, 8.5, 400.0)
    for text, problem in [
        ("47,8", "three numbers"),
        ("91,8,0", "latitude"),
        ("1,181,0", "longitude"),
    ]:
        with pytest.raises(OptionError, match=f"--origin.*{problem}"):
            Origin.parse(text)
    with pytest.raises(OptionError, match="finite"):
        Origin.parse("nan,8,0")


def test_enu_round_trip_is_within_a_centimetre(trap_run):
    _, result = trap_run
    for m in _waypoints(result, tolerance=0.05):
        np.testing.assert_allclose(to_enu(m.geodetic, ZURICH), m.enu, atol=0.01)
        assert m.enu[0, 2] == 10.0  # a 2D run flies 10 m above the origin by default


@pytest.mark.filterwarnings("ignore::swarmfield.errors.SpeedWarning")  # paper-like dynamics
def test_3d_keeps_its_heights_and_scale_stretches(run_3d):
    (m,) = waypoints(run_3d, ZURICH, tolerance=0.01, scale=2.0, altitude=5.0)[:1]
    i = 0
    start = run_3d.X[0, i]
    np.testing.assert_allclose(m.enu[0], [2 * start[0], 2 * start[1], 2 * start[2] + 5.0])


def _wpl_items(text, tmp_path):
    mavwp = pytest.importorskip("pymavlink.mavwp", reason="pymavlink is not installed")
    path = tmp_path / "mission.waypoints"
    path.write_text(text)
    loader = mavwp.MAVWPLoader()
    loader.load(str(path))
    return [loader.wp(k) for k in range(loader.count())]


def test_wpl_files_load_in_pymavlink_and_round_trip(trap_run, tmp_path):
    _, result = trap_run
    missions = _waypoints(result, spacing=0.005)
    files = mission_files(missions, "qgc-wpl")
    assert sorted(files) == [f"uav-{i}.waypoints" for i in range(1, result.scenario.n + 1)]
    for m in missions:
        items = _wpl_items(files[f"uav-{m.uav}.waypoints"], tmp_path)
        speeds = len(m.speed_changes())
        assert len(items) == len(m.t) + 2 + speeds  # home, take-off, waypoints, speeds
        assert items[0].current == 1 and items[0].frame == 0
        assert items[1].command == NAV_TAKEOFF
        assert [w.command for w in items[2:4]] == [NAV_WAYPOINT, DO_CHANGE_SPEED]
        assert {w.command for w in items[2:]} == {NAV_WAYPOINT, DO_CHANGE_SPEED}
        assert all(w.autocontinue == 1 for w in items[1:])
        assert all(w.frame == (2 if w.command == DO_CHANGE_SPEED else 3) for w in items[1:])
        home_alt = items[0].z
        geodetic = np.array([[w.x, w.y, w.z + home_alt] for w in items if w.command == 16][1:])
        np.testing.assert_allclose(to_enu(geodetic, ZURICH), m.enu, atol=0.01)


def test_plan_files_match_the_documented_schema_and_round_trip(trap_run):
    jsonschema = pytest.importorskip("jsonschema", reason="jsonschema is not installed")
    _, result = trap_run
    schema = json.loads((DATA / "qgc-plan.schema.json").read_text())
    missions = _waypoints(result)
    files = mission_files(missions, "qgc-plan")
    for m in missions:
        plan = json.loads(files[f"uav-{m.uav}.plan"])
        jsonschema.validate(plan, schema)
        home = plan["mission"]["plannedHomePosition"]
        items = plan["mission"]["items"]
        count = len(m.t) + 1 + len(m.speed_changes())
        assert [i["doJumpId"] for i in items] == list(range(1, count + 1))
        nav = [i for i in items[1:] if i["command"] == NAV_WAYPOINT]
        geodetic = np.array([[*i["params"][4:6], i["params"][6] + home[2]] for i in nav])
        np.testing.assert_allclose(to_enu(geodetic, ZURICH), m.enu, atol=0.01)
    with pytest.raises(jsonschema.ValidationError):  # the schema is not vacuous
        jsonschema.validate({**plan, "fileType": "Mission"}, schema)


def test_csv_holds_every_waypoint(trap_run):
    _, result = trap_run
    missions = _waypoints(result, spacing=0.01)
    rows = list(csv.DictReader(mission_files(missions, "csv")["waypoints.csv"].splitlines()))
    assert len(rows) == sum(len(m.t) for m in missions)
    first = [r for r in rows if r["uav"] == "2"]
    geodetic = np.array([[float(r[k]) for k in ("lat", "lon", "alt")] for r in first])
    np.testing.assert_allclose(to_enu(geodetic, ZURICH), missions[1].enu, atol=0.01)


def test_speed_changes_follow_the_stated_rule():
    """Legs of 1, 1.05, 1.2, 1.2, 0.01 and 3 m in a second each, the last one descending."""
    steps = [1, 1.05, 1.2, 1.2, 0.01, 3]
    east = np.concatenate([[0], np.cumsum(steps)])
    enu = np.column_stack([east, np.zeros(7), [10, 10, 10, 10, 10, 10, 4]])
    m = Waypoints(1, np.arange(7.0), enu, enu, np.zeros(3))
    np.testing.assert_allclose(m.speeds, steps)
    np.testing.assert_allclose(m.climbs, [0, 0, 0, 0, 0, -6])
    assert m.speed_changes() == [(1, 1.0), (3, 1.2), (5, SPEED_MIN), (6, 3.0)]
    m.speed_step = 0.01
    assert m.speed_changes() == [(1, 1.0), (2, 1.05), (3, 1.2), (5, SPEED_MIN), (6, 3.0)]
    assert m.mean_speed == pytest.approx(sum(steps) / 6)
    assert speed_warning([]) is None
    assert "6 m/s descending (UAV 1, leg 6)" in speed_warning([m])
    m.enu[-1, 2] = 10
    assert speed_warning([m]) is None


def _in_force(items):
    """The speed in force on each leg, walking ``(command, param1, param2, param3)`` items
    as a flight stack does: a DO_CHANGE_SPEED holds from the waypoint before it on."""
    legs, speed, seen = [], None, 0
    for command, p1, p2, p3 in items:
        if command == DO_CHANGE_SPEED:
            assert (p1, p3) == (1, -1)  # ground speed, throttle unchanged
            speed = p2
        elif command == NAV_WAYPOINT:
            assert (speed is None) == (seen == 0)  # set before the first leg, not before
            legs += [speed] if seen else []
            seen += 1
    return np.array(legs, dtype=float)


@pytest.mark.parametrize("fmt", ["qgc-wpl", "qgc-plan"])
def test_each_leg_has_its_planned_speed_in_both_formats(trap_run, tmp_path, fmt):
    """Read from the files alone: the speed in force on every leg is the leg's horizontal
    length (from the waypoints' coordinates) over its time (from the CSV), within the step."""
    _, result = trap_run
    step = 0.2
    missions = _waypoints(result, spacing=0.01, speed_step=step)
    rows = list(csv.DictReader(mission_files(missions, "csv")["waypoints.csv"].splitlines()))
    files = mission_files(missions, fmt)
    for m in missions:
        text = files[f"uav-{m.uav}.{'waypoints' if fmt == 'qgc-wpl' else 'plan'}"]
        if fmt == "qgc-wpl":
            items = _wpl_items(text, tmp_path)[1:]
            fields = [(w.command, w.param1, w.param2, w.param3, w.x, w.y) for w in items]
        else:
            plan = json.loads(text)["mission"]
            fields = [(i["command"], *i["params"][:3], *i["params"][4:6]) for i in plan["items"]]
            assert plan["cruiseSpeed"] == plan["hoverSpeed"] == round(m.mean_speed, 3)
        legs = _in_force([f[:4] for f in fields])
        where = [f[4:] for f in fields if f[0] == NAV_WAYPOINT]
        enu = to_enu(np.column_stack([where, np.full(len(where), ZURICH.alt)]), ZURICH)
        times = np.array([float(r["t"]) for r in rows if r["uav"] == str(m.uav)])
        planned = np.linalg.norm(np.diff(enu[:, :2], axis=0), axis=1) / np.diff(times)
        assert len(legs) == len(planned) > 10
        np.testing.assert_allclose(legs, np.maximum(planned, SPEED_MIN), atol=step + 0.01)
        assert len(m.speed_changes()) < len(legs)  # the step thins the changes


def test_paper_scale_speeds_warn_once_naming_the_range(trap_run, tmp_path):
    folder, result = trap_run
    with pytest.warns(SpeedWarning, match=r"m/s horizontally \(UAV \d, leg \d+\)") as caught:
        waypoints(result, ZURICH)  # --scale 1: about 100 m/s
    assert len(caught) == 1 and "WPNAV_SPEED" in str(caught[0].message)
    origin = "47.397742,8.545594,488"
    res = runner.invoke(
        app, ["export", str(folder), "--origin", origin, "--out", str(tmp_path / "a")]
    )
    warned = [line for line in res.output.splitlines() if line.startswith("warning:")]
    assert res.exit_code == 0 and len(warned) == 1 and "scale" in warned[0]
    res = runner.invoke(
        app,
        [
            "export",
            str(folder),
            "--origin",
            origin,
            "--scale",
            "0.01",
            "--out",
            str(tmp_path / "b"),
        ],
    )
    assert res.exit_code == 0 and "warning" not in res.output


def test_export_writes_into_the_run_folder_and_refuses_bad_options(trap_run):
    folder, _result = trap_run
    origin = "47.397742,8.545594,488"
    res = runner.invoke(app, ["export", str(folder), "--origin", origin, "--format", "qgc-wpl"])
    assert res.exit_code == 0, res.output
    written = sorted(p.name for p in (folder / "missions-qgc-wpl").iterdir())
    assert written == [".swarmfield"] + [f"uav-{i}.waypoints" for i in range(1, 6)]
    again = runner.invoke(app, ["export", str(folder), "--origin", origin, "--format", "qgc-wpl"])
    assert again.exit_code == 2 and "--force" in again.output
    for args, problem in [
        (["--origin", "47,8"], "--origin"),
        (["--origin", origin, "--spacing", "1e-9"], "more waypoints than a mission holds"),
        (["--origin", origin, "--spacing", "-1"], "--spacing"),
        (["--origin", origin, "--spacing", "1", "--tolerance", "1"], "give one"),
        (["--origin", origin, "--format", "kml"], "--format"),
        (["--origin", origin, "--speed-step", "0"], "--speed-step"),
        ([], "--origin"),
    ]:
        res = runner.invoke(app, ["export", str(folder), *args, "--out", str(folder / "x")])
        assert res.exit_code == 2, (args, res.output)
        assert problem in res.output and len(res.output.strip().splitlines()) == 1
        assert not (folder / "x").exists()


def test_missing_pymap3d_names_the_extra(trap_run, monkeypatch, tmp_path):
    import sys

    monkeypatch.setitem(sys.modules, "pymap3d", None)
    folder, _ = trap_run
    out = tmp_path / "m"
    res = runner.invoke(app, ["export", str(folder), "--origin", "47,8,400", "--out", str(out)])
    assert res.exit_code == 2 and "needs pymap3d" in res.output and "[missions]" in res.output
    assert not out.exists()
