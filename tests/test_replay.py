"""The browser replay (``swarmfield view``): the figure's contents, escaping of user text, and
the page itself in a real headless browser (Debian's chromium driven by playwright)."""

from __future__ import annotations

import html
import io
import itertools
import re
import shutil
import sys

import numpy as np
import pytest
from typer.testing import CliRunner

from conftest import PAPER_41, SCENARIOS
from swarmfield.cli import app
from swarmfield.engine.simulate import simulate
from swarmfield.errors import MissingExtraError
from swarmfield.model.scenario import load_scenario, scenario_from_dict
from swarmfield.studies.reproduce import scenario_path

pytest.importorskip("plotly", reason="the view extra (plotly) is not installed")
from swarmfield.export import replay

runner = CliRunner()
BROWSER = shutil.which("chromium") or shutil.which("chromium-browser")
HOSTILE = "</script><script>window.hacked = 1</script><b>bold</b> & more"


@pytest.fixture(scope="module")
def escape_run(tmp_path_factory):
    """Section 4.3, left-open trap, shortened: escapes happen, the goal is not needed."""
    sc = load_scenario(
        scenario_path("paper-4.3-left-open.yaml"), ["sim.t_max=0.2", "sim.stall=null"]
    )
    result = simulate(sc)
    assert any(e["kind"] == "escape" for e in result.events)
    folder = tmp_path_factory.mktemp("runs") / "trap"
    result.save(folder)
    return folder, result


@pytest.fixture(scope="module")
def trap_3d_run(tmp_path_factory):
    """The 3D cup, shortened: a rotatable scene with boxes and an escape."""
    result = simulate(load_scenario(SCENARIOS / "example-3d-trap.yaml", ["sim.t_max=0.15"]))
    folder = tmp_path_factory.mktemp("runs") / "cup"
    result.save(folder)
    return folder, result


@pytest.fixture(scope="module")
def hostile_run(tmp_path_factory):
    data = dict(PAPER_41, name=HOSTILE, sim={"dt": 1e-3, "t_max": 0.05, "tol": 0.01})
    result = simulate(scenario_from_dict(data))
    folder = tmp_path_factory.mktemp("runs") / "hostile"
    result.save(folder)
    return folder, result


def _trace(fig, name):
    return next(t for t in fig.data if t.name == name)


def test_frames_move_the_uav_markers_to_the_recorded_positions(escape_run):
    _, result = escape_run
    fig = replay.replay_figure(result, max_frames=30)
    assert 2 <= len(fig.frames) <= 30
    frames = replay.frame_indices(len(result.t), 30)
    assert frames[0] == 0 and frames[-1] == len(result.t) - 1
    uavs = next(i for i, t in enumerate(fig.data) if t.name == "UAVs")
    for frame, k in zip(fig.frames, frames, strict=True):
        marker = frame.data[frame.traces.index(uavs)]
        np.testing.assert_allclose(marker.x, result.X[k, :, 0], atol=1e-6)
        np.testing.assert_allclose(marker.y, result.X[k, :, 1], atol=1e-6)
    assert len(fig.layout.sliders[0].steps) == len(frames)
    assert [b.label for b in fig.layout.updatemenus[0].buttons] == ["Play", "Pause"]


def test_hover_carries_uav_time_speed_and_deviation(escape_run):
    _, result = escape_run
    fig = replay.replay_figure(result, max_frames=10)
    k = replay.frame_indices(len(result.t), 10)[3]
    frame = fig.frames[3]
    uavs = next(t for t in frame.data if t.name == "UAVs")
    data = np.asarray(uavs.customdata)
    np.testing.assert_array_equal(data[:, 0], np.arange(1, result.scenario.n + 1))
    np.testing.assert_allclose(data[:, 1], result.t[k])
    np.testing.assert_allclose(data[:, 2], np.linalg.norm(result.u[k], axis=1))
    np.testing.assert_allclose(data[:, 3], np.linalg.norm(result.X[k] - result.goals[k], axis=1))
    assert "UAV" in uavs.hovertemplate and "speed" in uavs.hovertemplate


def test_escape_events_are_marked_where_they_began_and_ended(escape_run):
    _, result = escape_run
    fig = replay.replay_figure(result, max_frames=10)
    escapes = [e for e in result.events if e["kind"] == "escape"]
    starts = _trace(fig, "escape start")
    np.testing.assert_allclose(starts.x, [e["trap"][0] for e in escapes], atol=1e-6)
    assert all(f"UAV {e['uav']}" in text for e, text in zip(escapes, starts.text, strict=True))
    ends = _trace(fig, "escape end")
    finished = [e for e in escapes if e["t_end"] is not None]
    want = ["triangle-up" if e["outcome"] == "escaped" else "x" for e in finished]
    assert list(ends.marker.symbol) == want and "triangle-up" in want
    colours = {c.lower() for c in replay.uav_colours(result.scenario.n)}
    for name in ("escape start", "escape end"):
        trace = [t for t in fig.data if t.name == name]
        for t in trace:  # no escape marker reuses a UAV's colour
            assert t.marker.color.lower() not in colours


def test_links_follow_the_formation_edges(escape_run):
    _, result = escape_run
    fig = replay.replay_figure(result, max_frames=5)
    links = _trace(fig, "links")
    edges = result.scenario.formation_model.edges
    xs = np.asarray(links.x, dtype=float)
    assert np.isnan(xs).sum() == len(edges) - 1  # a break between two links
    i, j = edges[0]
    assert xs[:2] == pytest.approx([result.X[0, i, 0], result.X[0, j, 0]], abs=1e-6)


def test_moving_obstacles_move_with_the_frames(tmp_path):
    sc = load_scenario(SCENARIOS / "example-moving.yaml", ["sim.t_max=2"])
    result = simulate(sc)
    fig = replay.replay_figure(result, max_frames=5)
    solid = next(i for i, t in enumerate(fig.data) if t.name == "obstacle")
    first, last = fig.frames[0], fig.frames[-1]
    y0 = np.nanmean(np.array(first.data[first.traces.index(solid)].y, dtype=float))
    y1 = np.nanmean(np.array(last.data[last.traces.index(solid)].y, dtype=float))
    # the circle moves at (0, -3): its outline's mean y falls by 3 * t
    assert y0 - y1 == pytest.approx(3 * result.t[-1], rel=1e-3)
    from swarmfield.plot.figures import view_extent

    lo, hi = view_extent(result)
    assert list(fig.layout.xaxis.range) == pytest.approx([lo[0], hi[0]])


def test_3d_replay_is_a_scene_at_equal_scale():
    sc = load_scenario(SCENARIOS / "example-3d-trap.yaml", ["sim.t_max=0.05"])
    result = simulate(sc)
    fig = replay.replay_figure(result, max_frames=5)
    scene = fig.layout.scene
    spans = np.array([r[1] - r[0] for r in (scene.xaxis.range, scene.yaxis.range,
                                            scene.zaxis.range)])  # fmt: skip
    ratio = np.array([scene.aspectratio.x, scene.aspectratio.y, scene.aspectratio.z])
    np.testing.assert_allclose(ratio, spans / spans.max())
    assert scene.zaxis.title.text == "z"
    assert any(t.type == "mesh3d" for t in fig.data)


def test_user_text_is_escaped(hostile_run):
    _, result = hostile_run
    page = replay.replay_html(result, max_frames=5)
    assert f"<title>{html.escape(HOSTILE)}" in page
    assert "<script>window.hacked" not in page and "</script><script>window" not in page


def test_view_writes_into_the_run_folder_by_default(escape_run):
    folder, _ = escape_run
    res = runner.invoke(app, ["view", str(folder), "--frames", "20"])
    assert res.exit_code == 0, res.output
    page = (folder / "replay.html").read_text(encoding="utf-8")
    assert page.lower().startswith("<!doctype html>") and "Plotly.newPlot" in page
    assert re.search(r"<script[^>]+src=", page) is None  # plotly.js is inside


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--out", "x.png"], "--out"),
        (["--frames", "1"], "--frames"),
    ],
)
def test_view_refuses_bad_options_in_one_line(escape_run, args, message):
    folder, _ = escape_run
    res = runner.invoke(app, ["view", str(folder), *args])
    assert res.exit_code == 2
    assert message in res.output and "Traceback" not in res.output


def test_view_of_a_folder_that_is_not_a_run(tmp_path):
    res = runner.invoke(app, ["view", str(tmp_path)])
    assert res.exit_code == 2 and "not a run folder" in res.output


@pytest.mark.parametrize("module", ["plotly", "plotly.graph_objects", "plotly.io"])
def test_missing_plotly_names_the_extra(escape_run, monkeypatch, tmp_path, module):
    monkeypatch.setitem(sys.modules, module, None)
    with pytest.raises(MissingExtraError, match=r"\[view\]"):
        replay.replay_figure(escape_run[1])
    res = runner.invoke(app, ["view", str(escape_run[0]), "--out", str(tmp_path / "r.html")])
    assert res.exit_code == 2 and "needs plotly" in res.output
    assert not (tmp_path / "r.html").exists()


@pytest.mark.skipif(BROWSER is None, reason="no chromium installed (apt-get install chromium)")
@pytest.mark.parametrize("run", ["escape_run", "hostile_run", "trap_3d_run"])
def test_page_in_a_real_browser(run, request, tmp_path):
    """Loads with no console error and fits a 1400 x 900 window, the slider moves the
    markers, hover names the UAV (in 2D, where a marker's pixel is known), and the screenshot
    is not blank; the hostile title runs no script."""
    playwright = pytest.importorskip("playwright.sync_api", reason="playwright is not installed")
    from matplotlib.image import imread

    _folder, result = request.getfixturevalue(run)
    page_file = tmp_path / "replay.html"
    replay.write_replay(result, page_file, max_frames=40)
    flags = ["--no-sandbox", "--disable-gpu", "--disable-background-networking"]
    flags += ["--disable-component-update", "--disable-sync", "--no-first-run"]
    with playwright.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=BROWSER, args=flags)
        try:
            page = browser.new_page(viewport={"width": 1400, "height": 900})
            errors: list[str] = []
            requests: list[str] = []
            page.on("request", lambda r: requests.append(r.url))
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(page_file.as_uri())
            page.wait_for_function("document.getElementById('replay')?._fullLayout")
            gd = "document.getElementById('replay')"
            size = "[document.documentElement.scrollWidth, document.documentElement.scrollHeight]"
            assert page.evaluate(size) == [1400, 900]  # the page fits the window, no scrolling
            # the slider's ticks: one per label, the labels apart (not one tick per frame)
            drawn = "Array.from(document.querySelectorAll('.slider-tick-rect'))"
            ticks = page.evaluate(f"{drawn}.filter(e => e.getBBox().height > 0).length")
            labels = page.evaluate(
                "Array.from(document.querySelectorAll('.slider-labels .slider-label'))"
                ".map(e => { const r = e.getBoundingClientRect(); return [r.left, r.right]; })"
            )
            assert 2 <= len(labels) <= ticks + 1 and ticks <= len(labels) + 1
            edges = sorted(labels)
            assert all(a[1] <= b[0] for a, b in itertools.pairwise(edges))
            uavs = page.evaluate(f"{gd}.data.findIndex(t => t.name === 'UAVs')")
            before = page.evaluate(f"Array.from({gd}._fullData[{uavs}].x)")
            np.testing.assert_allclose(before, result.X[0, :, 0], atol=1e-6)
            rail = page.locator(".slider-rail-rect").bounding_box()
            page.mouse.click(rail["x"] + rail["width"] - 2, rail["y"] + rail["height"] / 2)
            page.wait_for_function(f"{gd}._fullData[{uavs}].x[0] !== {before[0]}")
            after = page.evaluate(f"Array.from({gd}._fullData[{uavs}].x)")
            np.testing.assert_allclose(after, result.X[-1, :, 0], atol=1e-6)
            if result.scenario.dim == 3:
                assert page.evaluate(f"{gd}._fullLayout.scene.aspectmode") == "manual"
                assert page.locator(".gl-container canvas").count() >= 1  # WebGL scene drawn
            else:  # hover the leader's marker where it is drawn now
                _hover_leader(page, gd, uavs)
            shot = imread(io.BytesIO(page.screenshot()))
            assert page.evaluate("window.hacked === undefined")
            assert page.title().startswith(result.scenario.name[:10])
        finally:
            browser.close()
    assert errors == []
    assert {r.split(":", 1)[0] for r in requests} == {"file"}  # no network
    ink = (shot[..., :3] < 0.9).any(axis=-1).mean()
    assert 0.02 < ink < 0.9, ink  # neither blank nor a solid block


def _hover_leader(page, gd: str, uavs: int) -> None:
    """Move the mouse onto the leader's marker; the hover box names a UAV, its time, speed
    and deviation (the marker's, or a path point's under it: paths pass under markers)."""
    x, y = page.evaluate(
        f"""(() => {{ const g = {gd}, L = g._fullLayout, r = g.getBoundingClientRect();
        const t = g._fullData[{uavs}];
        return [r.left + L._size.l + L.xaxis.l2p(t.x[0]),
                r.top + L._size.t + L.yaxis.l2p(t.y[0])]; }})()"""
    )
    page.mouse.move(x, y)
    page.wait_for_selector(".hovertext", timeout=5000)
    hover = page.locator(".hovertext").first.text_content()
    assert re.fullmatch(r"UAV \d+t = [\d.e+-]+ sspeed [\d.e+-]+deviation [\d.e+-]+", hover)


def test_a_large_swarm_gets_a_page_of_bounded_size(monkeypatch, escape_run):
    _, result = escape_run
    monkeypatch.setattr(replay, "MAX_POSITIONS", 50)  # 5 UAVs: 10 positions per UAV
    fig = replay.replay_figure(result, max_frames=200)
    assert len(fig.frames) == 10
    assert all(len(t.x) == 10 for t in fig.data if (t.name or "").startswith("UAV "))
