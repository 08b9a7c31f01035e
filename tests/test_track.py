"""Tracking (``swarmfield track``): known paths flown on rotorpy's quadrotor within stated
errors, a plan through a gap whose flown version keeps its clearance, what the vehicle cannot
follow reported, and the command end to end."""

from __future__ import annotations

import json
import warnings
import zipfile

import numpy as np
import pytest
from typer.testing import CliRunner

from swarmfield.cli import app
from swarmfield.engine.simulate import simulate
from swarmfield.errors import MissingExtraError, OptionError, RunFolderError, TrackingWarning
from swarmfield.model.scenario import scenario_from_dict
from swarmfield.results.flown import FLOWN_FILE, TRACK_FOLDER, read_flown
from swarmfield.results.result import Result, Status

pytest.importorskip("rotorpy", reason="the flight extra (rotorpy) is not installed")
from swarmfield.cli.flight import Model
from swarmfield.flight import track as tracking
from swarmfield.flight.track import SMOOTHING, TILT_LIMIT, path_figures, reference, track

runner = CliRunner()


def _result(t: np.ndarray, X: np.ndarray, name: str = "path") -> Result:
    """A run that flew the paths ``X`` ``(T, n, d)`` at times ``t`` in an empty world."""
    n = X.shape[1]
    sc = scenario_from_dict(
        {
            "name": name,
            "sim": {"dt": float(t[1] - t[0]), "t_max": float(t[-1]) + 1.0, "tol": 0.05},
            "uavs": {"start": X[0].tolist(), "radius": 0.2},
            "formation": {
                "goal": X[-1, 0].tolist(),
                "offsets": (X[-1, 0] - X[-1]).tolist(),
                "edges": [[1, k] for k in range(2, n + 1)],
            },
            "planner": {"name": "apf"},
        }
    )
    return Result(
        scenario=sc,
        t=t,
        X=X,
        u=np.gradient(X, t, axis=0),
        force=np.zeros_like(X),
        goals=np.broadcast_to(X[-1], X.shape).copy(),
        in_zone=np.zeros(X.shape[:2], dtype=bool),
        status=Status.GOAL_REACHED,
        message="a path given",
        t_end=float(t[-1]),
        steps=len(t) - 1,
        path_length=np.linalg.norm(np.diff(X, axis=0), axis=-1).sum(axis=0),
        min_obstacle_clearance=np.inf,
        collisions=0,
    )


def _line(speed: float, accel: float, length: float, y: float = 5.0) -> tuple[np.ndarray, ...]:
    """Rest to ``speed`` at ``accel``, cruise, back to rest: ``length`` metres along x (2D)."""
    ramp = speed / accel
    cruise = (length - speed * ramp) / speed
    end = 2 * ramp + cruise
    t = np.arange(0.0, end + 0.005, 0.01)
    s = np.where(
        t < ramp,
        accel * t**2 / 2,
        np.where(
            t < ramp + cruise,
            speed * ramp / 2 + speed * (t - ramp),
            length - accel * (end - t) ** 2 / 2,
        ),
    )
    return t, np.stack([s, np.full_like(s, y)], axis=-1)[:, None, :]


@pytest.fixture(scope="module")
def line_run():
    return _result(*_line(speed=3.0, accel=2.0, length=20.0), name="line")


def test_a_straight_line_is_flown_within_2_cm_rms(line_run):
    s = track(line_run, jobs=1).summary
    (uav,) = s["uavs"]
    assert uav["rms_error"] < 0.02 and uav["max_error"] < 0.05
    assert uav["max_altitude_error"] < 0.05  # a 2D run's flight level, reported apart
    assert uav["followable"] and s["followable"] and s["warning"] is None
    assert s["flown"]["collisions"] == 0 and s["flown"]["min_clearance"] is None


def test_without_the_drag_feed_forward_the_controller_trails_by_the_drag(line_run):
    """rotorpy's SE3 controller has no integral action: at 3 m/s the drag it is not told of
    leaves it some 0.2 m behind, ten times the error with the feed-forward."""
    (uav,) = track(line_run, jobs=1, drag_feedforward=False).summary["uavs"]
    assert 0.1 < uav["rms_error"] < 0.3


def test_a_climbing_circle_is_flown_within_2_cm_rms():
    """3D: a helix of radius 3 m at 2 m/s (centripetal 1.3 m/s^2), climbing 0.2 m/s, after a
    2 s run-up from rest; the error counts all three axes."""
    t = np.arange(0.0, 8.005, 0.01)
    theta = np.where(t < 2.0, (2.0 / 3.0) * t**2 / 4.0, (2.0 / 3.0) * (t - 1.0))
    X = np.stack([3 * np.cos(theta), 3 * np.sin(theta), 2.0 + 0.2 * t], axis=-1)[:, None, :]
    tracking = track(_result(t, X, name="helix"), jobs=1)
    (uav,) = tracking.summary["uavs"]
    assert uav["rms_error"] < 0.02 and uav["max_error"] < 0.04 and uav["followable"]
    assert tracking.X.shape == (len(tracking.t), 1, 3)
    radius = np.linalg.norm(tracking.position[tracking.t > 3, 0, :2], axis=-1)
    np.testing.assert_allclose(radius, 3.0, atol=0.04)


def test_the_reference_is_the_planned_path_smoothed_with_consistent_derivatives(line_run):
    ref = reference(line_run, scale=2.0)
    assert ref.t[0] < 0 and ref.t[-1] == pytest.approx(line_run.t[-1])
    span = ref.t >= 0
    planned = np.interp(ref.t[span], line_run.t, line_run.X[:, 0, 0]) * 2.0
    np.testing.assert_allclose(ref.planned[span, 0, 0], planned, atol=1e-12)
    # a Gaussian of sigma moves a path under constant acceleration a by sigma^2 a / 2, and
    # no more where the acceleration steps (here 2 m/s^2 at scale 2)
    shift = np.abs(ref.x - ref.planned).max()
    assert shift <= 1.01 * SMOOTHING**2 * 4.0 / 2
    assert np.abs(ref.v[:, 0, 0]).max() == pytest.approx(6.0, rel=1e-3)  # 3 m/s at scale 2
    assert np.abs(ref.a[:, 0, 0]).max() < 4.0 + 1e-6  # its acceleration steps, smoothed
    assert np.abs(ref.v[0]).max() < 1e-5 and np.abs(ref.a[0]).max() < 1e-3  # hovering first


def test_a_reference_beyond_the_vehicle_is_reported_not_hidden():
    """Rest to 10 m/s in a third of a second (30 m/s^2) tilts the thrust some 70 degrees."""
    with pytest.warns(TrackingWarning, match=r"cannot follow the plan of 1 of 1 UAVs.*tilted"):
        s = track(_result(*_line(speed=10.0, accel=30.0, length=12.0)), jobs=1).summary
    (uav,) = s["uavs"]
    assert uav["reference_tilt_deg"] > TILT_LIMIT and not uav["followable"]
    assert not s["followable"] and "tilted" in s["warning"]


@pytest.fixture(scope="module")
def gap_run():
    """Two UAVs in a column through a 1.4 m gap in a wall, 3.5 m off the line from their
    start and a corner of the wall close by, planned by dsa-aapf with the safety filter and
    guidance (numpy engine)."""
    sc = scenario_from_dict(
        {
            "name": "gap",
            "sim": {"dt": 0.01, "t_max": 20, "tol": 0.05, "engine": "numpy"},
            "uavs": {"start": [[0, 2], [-1.5, 2]], "radius": 0.2, "v_max": 3, "a_max": 4},
            "formation": {"goal": [20, 8], "offsets": [[0, 0], [1.5, 0]], "edges": [[1, 2]]},
            "obstacles": [
                {"box": {"min": [9, -5], "max": [10, 4.8]}},
                {"box": {"min": [9, 6.2], "max": [10, 15]}},
            ],
            "planner": {
                "name": "dsa-aapf",
                "safety": {},
                "guidance": {},
                "controller": {"s": "sat", "phi": "linear", "mode": "cruise"},
            },
        }
    )
    result = simulate(sc)
    assert result.reached and result.collisions == 0
    return result


def test_a_path_through_a_gap_keeps_its_clearance_when_flown(gap_run):
    s = track(gap_run, jobs=1).summary
    planned, flown = s["planned"], s["flown"]
    assert planned["collisions"] == flown["collisions"] == 0
    assert flown["uav_collisions"] == 0
    assert planned["min_clearance"] == pytest.approx(gap_run.min_obstacle_clearance, abs=0.01)
    assert 0.3 < planned["min_clearance"] < 0.6  # it passes close to the wall's corner
    assert flown["min_clearance"] > planned["min_clearance"] - 0.05  # a body is 0.2 m
    assert all(u["rms_error"] < 0.05 and u["followable"] for u in s["uavs"])


def test_the_path_figures_count_an_entry_and_a_segment_through_a_wall():
    """The simulation's tests on a given path: entering a wall's reach is one collision, and
    so is a step that jumps through a thin wall between two samples outside it."""
    wall = {"box": {"min": [4.9, -10], "max": [5.1, 10]}}
    sc = scenario_from_dict(
        {
            "name": "wall",
            "uavs": {"start": [[0, 0], [0, 3]], "radius": 0.2},
            "formation": {"goal": [10, 0], "offsets": [[0, 0], [0, -3]], "edges": [[1, 2]]},
            "obstacles": [wall],
            "planner": {"name": "apf"},
        }
    )
    x = np.array([0.0, 4.0, 4.75, 4.0, 5.5, 6.0])  # UAV 1 touches, backs off, jumps through
    X = np.stack([np.stack([x, np.zeros(6)], -1), np.stack([x - 4.0, np.full(6, 3.0)], -1)], 1)
    figures = path_figures(sc, np.arange(6.0), X)
    assert figures["collisions"].tolist() == [2, 0]
    assert figures["min_clearance"][0] == pytest.approx(0.15)
    assert figures["uav_collisions"] == 0 and figures["min_uav_gap"] == pytest.approx(4.6)


def test_a_damaged_or_foreign_flown_file_is_refused(tmp_path):
    path = tmp_path / FLOWN_FILE
    np.savez(path, t=np.arange(3.0), X=np.zeros((3, 2, 2)))
    assert read_flown(path, 2, 2).X.shape == (3, 2, 2)
    with pytest.raises(RunFolderError, match="do not fit a run of 3 UAVs"):
        read_flown(path, 3, 2)
    np.savez(path, t=np.array([0.0, 2.0, 1.0]), X=np.zeros((3, 2, 2)))
    with pytest.raises(RunFolderError, match="not increasing"):
        read_flown(path, 2, 2)
    path.write_bytes(b"PK\x03\x04 not a zip")
    with pytest.raises(RunFolderError, match="damaged"):
        read_flown(path, 2, 2)
    path.unlink()
    with pytest.raises(RunFolderError, match="missing"):
        read_flown(path, 2, 2)


def test_an_unknown_model_or_a_bad_scale_is_refused_before_flying(line_run):
    assert [m.value for m in Model] == list(tracking.MODELS)  # the command's names
    with pytest.raises(OptionError, match="--model: unknown 'hexacopter'"):
        track(line_run, model="hexacopter")
    with pytest.raises(OptionError, match="--scale: must be a positive number"):
        track(line_run, scale=0.0)


def test_without_rotorpy_the_extra_is_named(line_run, monkeypatch):
    monkeypatch.setitem(tracking.MODELS, "quadrotor", ("rotorpy_absent.params", "none"))
    with pytest.raises(MissingExtraError, match=r"needs rotorpy: pip install .*\[flight\]"):
        track(line_run)


@pytest.fixture(scope="module")
def pair_folder(tmp_path_factory):
    """A run folder: two UAVs side by side along a short line."""
    t, X = _line(speed=2.0, accel=2.0, length=6.0)
    X = np.concatenate([X, X + np.array([0.0, 2.0])], axis=1)
    folder = tmp_path_factory.mktemp("runs") / "pair"
    _result(t, X, name="pair").save(folder)
    return folder


def _one_line_error(res, text: str) -> None:
    assert res.exit_code == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and text in lines[0]


def test_the_command_refuses_wrong_input_in_one_line(pair_folder, tmp_path):
    _one_line_error(runner.invoke(app, ["track", str(tmp_path)]), "not a run folder")
    out = ["--out", str(tmp_path / "t")]
    for bad in ("0", "-1", "nan"):
        res = runner.invoke(app, ["track", str(pair_folder), "--scale", bad, *out])
        _one_line_error(res, "--scale")
    for option, bad in (("--model", "hexa"), ("--smoothing", "0"), ("--jobs", "0")):
        res = runner.invoke(app, ["track", str(pair_folder), option, bad, *out])
        _one_line_error(res, option)
    (tmp_path / "t").mkdir()
    (tmp_path / "t" / "mine.txt").write_text("not swarmfield's")
    _one_line_error(runner.invoke(app, ["track", str(pair_folder), *out]), "did not write")
    assert not (pair_folder / TRACK_FOLDER).exists()


def test_the_command_end_to_end(pair_folder):
    """Two UAVs on two processes: the folder, its summary, the flown paths read back, the
    figure, a second run refused without --force, and the replay drawing the flown paths."""
    res = runner.invoke(app, ["track", str(pair_folder), "--jobs", "2"])
    assert res.exit_code == 0, res.output
    assert "worst RMS" in res.stdout and "wrote" in res.stdout
    track_dir = pair_folder / TRACK_FOLDER
    s = json.loads((track_dir / "summary.json").read_text())
    assert [u["uav"] for u in s["uavs"]] == [1, 2] and s["jobs"] == 2 and s["followable"]
    assert s["smoothing_s"] == SMOOTHING and s["rate_hz"] == 100 and s["scale"] == 1
    assert s["worst_rms_error"] < 0.02 and s["flown"]["uav_collisions"] == 0
    assert s["flown"]["min_uav_gap"] == pytest.approx(1.6, abs=0.02)
    assert s["vehicle"]["mass_kg"] == 0.5 and s["vehicle"]["controller"]["name"]
    with zipfile.ZipFile(track_dir / FLOWN_FILE) as archive:
        names = {n.removesuffix(".npy") for n in archive.namelist()}
    assert {"t", "X", "position", "attitude", "rotor_speeds", "reference"} <= names
    flown = read_flown(track_dir / FLOWN_FILE, 2, 2)
    assert flown.X.shape == (len(flown.t), 2, 2)
    assert (track_dir / "track.png").stat().st_size > 10_000
    again = runner.invoke(app, ["track", str(pair_folder), "-q"])
    _one_line_error(again, "add --force")
    assert runner.invoke(app, ["track", str(pair_folder), "-q", "--force"]).exit_code == 0
    pytest.importorskip("plotly", reason="the view extra (plotly) is not installed")
    from swarmfield.export.replay import replay_figure

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fig = replay_figure(Result.load(pair_folder), max_frames=5)
    dashed = [tr for tr in fig.data if tr.name and tr.name.endswith("flown")]
    assert [tr.name for tr in dashed] == ["UAV 1 flown", "UAV 2 flown"]
    assert dashed[0].line.dash == "dash" and "flown" in fig.layout.title.text


def test_the_help_names_the_default_smoothing():
    res = runner.invoke(app, ["track", "--help"], env={"COLUMNS": "200"})
    assert res.exit_code == 0 and f"{SMOOTHING:g}, swarmfield.flight.track.SMOOTHING" in res.output
