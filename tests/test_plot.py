"""Figures and animations contain what they claim; plotting stays out of the core."""

from __future__ import annotations

import subprocess
import sys

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.colors import to_hex
from PIL import Image

from swarmfield import plot
from swarmfield.engine.simulate import simulate
from swarmfield.model.scenario import load_scenario
from swarmfield.studies.reproduce import scenario_path

matplotlib.use("Agg")


@pytest.fixture(scope="module")
def run_2d():
    return simulate(load_scenario(scenario_path("paper-4.3-bottom-open.yaml"), ["sim.t_max=0.4"]))


@pytest.fixture(scope="module")
def run_3d():
    return simulate(load_scenario(scenario_path("example-3d.yaml")))


def test_trajectory_draws_every_uav_obstacle_link_and_event(run_2d):
    fig, h = plot.trajectory(run_2d, instants=4)
    sc = run_2d.scenario
    assert len(h["uav_lines"]) == sc.n
    assert to_hex(h["uav_lines"][0].get_color()) == "#000000"
    assert len(h["obstacles"]) == sc.world.n_obstacles
    assert len(h["zones"]) >= 1
    assert len(h["links"]) == 4 * len(sc.formation.edges)
    finished = sum(e["t_end"] is not None for e in run_2d.events)
    assert len(run_2d.events) >= 1 and len(h["events"]) == len(run_2d.events) + finished
    ax = fig.axes[0]
    assert ax.get_aspect() == 1.0 and "dsa-aapf" in ax.get_title()
    plt.close(fig)


def test_trajectory_draws_into_a_given_axis(run_2d):
    fig, ax = plt.subplots()
    got, _ = plot.trajectory(run_2d, ax=ax)
    assert got is fig and len(fig.axes) == 1
    plt.close(fig)


def test_deviation_has_one_panel_per_axis_and_marks_tolerance(run_2d, run_3d):
    for result in (run_2d, run_3d):
        fig, h = plot.deviation(result)
        d, n = result.scenario.dim, result.scenario.n
        assert len(fig.axes) == d and len(h["lines"]) == d * n
        np.testing.assert_allclose(h["lines"][1].get_ydata(), (result.X - result.goals)[:, 1, 0])
        plt.close(fig)


def test_speed_shades_zones_and_escapes(run_2d):
    fig, h = plot.speed(run_2d)
    assert len(h["lines"]) == run_2d.scenario.n
    assert len(h["escapes"]) == len(run_2d.events) and h["zones"]
    plt.close(fig)


def test_3d_trajectory_has_a_3d_view_and_two_projections(run_3d):
    fig, h = plot.trajectory_3d(run_3d)
    assert len(fig.axes) == 3 and fig.axes[0].name == "3d"
    assert len(h["uav_lines"]) == run_3d.scenario.n
    assert len(h["obstacles"]) == run_3d.scenario.world.n_obstacles
    assert len(h["projection_lines"]) == 2 * run_3d.scenario.n
    plt.close(fig)


def _overlap(a, b) -> float:
    """Area shared by two display-space bounding boxes."""
    w = min(a.x1, b.x1) - max(a.x0, b.x0)
    h = min(a.y1, b.y1) - max(a.y0, b.y0)
    return max(w, 0.0) * max(h, 0.0)


@pytest.fixture(scope="module")
def run_polygons():
    """A generated world of polygons with a six-UAV grid formation (legend and data)."""
    from swarmfield.model.scenario import scenario_from_dict
    from swarmfield.studies.worlds import generate

    data = generate("polygons", 0, 0, {"uavs": 6, "shape": "grid"})
    data["sim"]["t_max"] = 0.5
    return simulate(scenario_from_dict(data))


@pytest.mark.parametrize("which", ["run_2d", "run_polygons"])
def test_legends_cover_no_data(which, request):
    result = request.getfixturevalue(which)
    for make in (plot.trajectory, plot.deviation, plot.speed):
        fig, _ = make(result)
        fig.canvas.draw()
        legends = [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
        assert legends, make.__name__
        for legend in legends:
            box = legend.get_window_extent()
            for ax in fig.axes:  # not over any panel's data area, nor its title
                assert _overlap(box, ax.get_window_extent()) == 0, make.__name__
                assert _overlap(box, ax.title.get_window_extent()) == 0, make.__name__
        plt.close(fig)


@pytest.mark.parametrize("n", [1, 5, 11, 12, 40, 100])
def test_one_colour_per_uav(n):
    colours = {to_hex(c) for c in plot.uav_colours(n)}
    assert len(colours) == n and "#ffffff" not in colours


def test_no_marker_or_band_reuses_a_uav_colour(run_2d):
    uav = {to_hex(c) for c in plot.uav_colours(run_2d.scenario.n)}
    fig, h = plot.trajectory(run_2d)
    assert h["events"]
    for marker in h["events"]:
        assert {to_hex(c) for c in marker.get_facecolors()} == {"#ffffff"}
        assert {to_hex(c) for c in marker.get_edgecolors()} == {"#000000"}
    plt.close(fig)
    fig, h = plot.speed(run_2d)
    for span in h["escapes"]:
        assert span.get_facecolor()[3] == 0 and to_hex(span.get_edgecolor()) not in uav
    plt.close(fig)
    fig, _ = plot.deviation(run_2d)
    marks = [
        a
        for a in fig.axes[0].patches + fig.axes[0].lines
        if a.get_label() in ("tolerance", "t_end")
    ]
    assert len(marks) == 2
    for mark in marks:
        assert (
            to_hex(mark.get_facecolor() if hasattr(mark, "get_facecolor") else mark.get_color())
            not in uav
        )
    plt.close(fig)


def test_3d_axes_are_at_equal_scale_with_their_labels_on_their_own_panel(run_3d):
    fig, h = plot.trajectory_3d(run_3d)
    ax3 = h["axes_3d"]
    spans = np.array([np.ptp(getattr(ax3, f"get_{a}lim")()) for a in "xyz"])
    aspect = ax3.get_box_aspect()
    np.testing.assert_allclose(aspect / aspect.max(), spans / spans.max(), rtol=1e-6)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    for label in (ax3.xaxis.label, ax3.yaxis.label, ax3.zaxis.label):
        box = label.get_window_extent(renderer)
        assert label.get_text() in "xyz" and label.get_text()
        for other in fig.axes[1:]:  # the projections
            assert _overlap(box, other.get_tightbbox(renderer)) == 0, label.get_text()
    plt.close(fig)


def test_field_map_axes_are_labelled_and_its_legend_is_outside():
    sc = load_scenario(scenario_path("paper-4.3-left-open.yaml"))
    fig, _ = plot.field_map(sc, resolution=40)
    ax = fig.axes[0]
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("x", "y")
    fig.canvas.draw()
    assert _overlap(ax.get_legend().get_window_extent(), ax.get_window_extent()) == 0
    plt.close(fig)


def test_field_map_finds_the_local_minimum_of_the_u_trap():
    sc = load_scenario(scenario_path("paper-4.3-left-open.yaml"))
    fig, h = plot.field_map(sc, resolution=120)
    minima = h["minima"]
    assert len(minima) >= 1
    # The trap: inside the U (x 4-9, y 3-10), against its closed end.
    inside = (minima[:, 0] > 4) & (minima[:, 0] < 9) & (minima[:, 1] > 3) & (minima[:, 1] < 10)
    assert inside.any()
    plt.close(fig)


def test_classical_field_minimum_is_where_apf_stalls():
    """apf's leader has no consensus term: it stops in the classical map's minimum."""
    sets = ["planner.name=apf", "sim.t_max=0.3"]
    sc = load_scenario(scenario_path("paper-4.3-left-open.yaml"), sets)
    minima = plot.local_minima(sc, resolution=120)
    stuck = simulate(sc).X[-1, 0]
    assert np.min(np.linalg.norm(minima - stuck, axis=1)) < 0.05


def test_field_map_without_obstacles_has_no_minimum():
    sc = load_scenario(scenario_path("paper-4.1-group3.yaml"), ["obstacles=[]"])
    assert len(plot.local_minima(sc, resolution=60)) == 0


@pytest.mark.parametrize("suffix", [".gif", ".mp4"])
def test_animation_writes_the_requested_frames(run_2d, tmp_path, suffix):
    out = tmp_path / f"run{suffix}"
    frames = plot.animate(run_2d, out, fps=10, speed=0.04)
    assert frames == len(plot.animate.__globals__["frame_times"](run_2d, 10, 0.04))
    assert frames == int(np.floor(run_2d.t[-1] / 0.04 * 10)) + 1
    assert out.stat().st_size > 1000
    if suffix == ".gif":
        with Image.open(out) as im:
            assert im.n_frames == frames


def test_importing_and_running_the_core_does_not_import_matplotlib():
    code = (
        "import sys, swarmfield\n"
        "from swarmfield.studies.reproduce import scenario_path\n"
        "r = swarmfield.simulate(swarmfield.load_scenario(scenario_path('paper-4.1-group3.yaml'),"
        " ['sim.t_max=0.01']))\n"
        "from swarmfield import cli\n"
        "assert 'matplotlib' not in sys.modules, 'matplotlib imported'\n"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert res.returncode == 0, res.stderr
