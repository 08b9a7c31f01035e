"""Missions for flight stacks (``swarmfield export``): thinning, geodetic conversion and the
files, read back by real clients (pymavlink's waypoint loader, a JSON schema validator)."""

from __future__ import annotations

import csv
import itertools
import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString
from typer.testing import CliRunner

from conftest import DATA, SCENARIOS
from swarmfield.cli import app
from swarmfield.engine.simulate import simulate
from swarmfield.errors import OptionError
from swarmfield.export.missions import (
    NAV_TAKEOFF,
    NAV_WAYPOINT,
    Origin,
    mission_files,
    resample,
    simplify,
    to_enu,
    waypoints,
)
from swarmfield.model.scenario import load_scenario
from swarmfield.studies.reproduce import scenario_path

pytest.importorskip("pymap3d", reason="the missions extra (pymap3d) is not installed")
runner = CliRunner()
ZURICH = Origin(47.397742, 8.545594, 488.0)


@pytest.fixture(scope="module")
def trap_run(tmp_path_factory):
    sc = load_scenario(scenario_path("paper-4.3-left-open.yaml"), ["sim.t_max=0.2"])
    result = simulate(sc)
    folder = tmp_path_factory.mktemp("runs") / "trap"
    result.save(folder)
    return folder, result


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
    for m in waypoints(result, ZURICH, tolerance=0.05):
        np.testing.assert_allclose(to_enu(m.geodetic, ZURICH), m.enu, atol=0.01)
        assert m.enu[0, 2] == 10.0  # a 2D run flies 10 m above the origin by default


def test_3d_keeps_its_heights_and_scale_stretches(run_3d):
    (m,) = waypoints(run_3d, ZURICH, tolerance=0.01, scale=2.0, altitude=5.0)[:1]
    i = 0
    start = run_3d.X[0, i]
    np.testing.assert_allclose(m.enu[0], [2 * start[0], 2 * start[1], 2 * start[2] + 5.0])


def test_wpl_files_load_in_pymavlink_and_round_trip(trap_run, tmp_path):
    mavwp = pytest.importorskip("pymavlink.mavwp", reason="pymavlink is not installed")
    _, result = trap_run
    missions = waypoints(result, ZURICH, spacing=0.5)
    files = mission_files(result, missions, "qgc-wpl", 1.0)
    assert sorted(files) == [f"uav-{i}.waypoints" for i in range(1, result.scenario.n + 1)]
    for m in missions:
        path = tmp_path / f"uav-{m.uav}.waypoints"
        path.write_text(files[path.name])
        loader = mavwp.MAVWPLoader()
        assert loader.load(str(path)) == len(m.t) + 2  # home, take-off, the waypoints
        items = [loader.wp(k) for k in range(loader.count())]
        assert items[0].current == 1 and items[0].frame == 0
        assert items[1].command == NAV_TAKEOFF
        assert {w.command for w in items[2:]} == {NAV_WAYPOINT}
        assert all(w.frame == 3 and w.autocontinue == 1 for w in items[1:])
        home_alt = items[0].z
        geodetic = np.array([[w.x, w.y, w.z + home_alt] for w in items[2:]])
        np.testing.assert_allclose(to_enu(geodetic, ZURICH), m.enu, atol=0.01)


def test_plan_files_match_the_documented_schema_and_round_trip(trap_run):
    jsonschema = pytest.importorskip("jsonschema", reason="jsonschema is not installed")
    _, result = trap_run
    schema = json.loads((DATA / "qgc-plan.schema.json").read_text())
    missions = waypoints(result, ZURICH)
    files = mission_files(result, missions, "qgc-plan", 1.0)
    for m in missions:
        plan = json.loads(files[f"uav-{m.uav}.plan"])
        jsonschema.validate(plan, schema)
        home = plan["mission"]["plannedHomePosition"]
        items = plan["mission"]["items"]
        assert [i["doJumpId"] for i in items] == list(range(1, len(m.t) + 2))
        geodetic = np.array([[*i["params"][4:6], i["params"][6] + home[2]] for i in items[1:]])
        np.testing.assert_allclose(to_enu(geodetic, ZURICH), m.enu, atol=0.01)
    with pytest.raises(jsonschema.ValidationError):  # the schema is not vacuous
        jsonschema.validate({**plan, "fileType": "Mission"}, schema)


def test_csv_holds_every_waypoint(trap_run):
    _, result = trap_run
    missions = waypoints(result, ZURICH, spacing=1.0)
    rows = list(
        csv.DictReader(mission_files(result, missions, "csv", 1.0)["waypoints.csv"].splitlines())
    )
    assert len(rows) == sum(len(m.t) for m in missions)
    first = [r for r in rows if r["uav"] == "2"]
    geodetic = np.array([[float(r[k]) for k in ("lat", "lon", "alt")] for r in first])
    np.testing.assert_allclose(to_enu(geodetic, ZURICH), missions[1].enu, atol=0.01)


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
