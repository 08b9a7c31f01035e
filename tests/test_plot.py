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


def test_3d_trajectory_has_a_3d_view_two_projections_and_a_legend(run_3d):
    fig, h = plot.trajectory_3d(run_3d)
    assert len(fig.axes) == 3 and fig.axes[0].name == "3d"
    assert len(h["uav_lines"]) == run_3d.scenario.n
    assert len(h["obstacles"]) == run_3d.scenario.world.n_obstacles
    assert len(h["projection_lines"]) == 2 * run_3d.scenario.n
    legend = h["projections"][0].get_legend()
    names = [t.get_text() for t in legend.get_texts()]
    assert names[:2] == ["UAV 1 (leader)", "UAV 2"] and "goal slots" in names
    plt.close(fig)


def test_3d_projections_fill_their_panels_and_the_z_ticks_are_few(run_3d):
    fig, h = plot.trajectory_3d(run_3d)
    fig.canvas.draw()
    for ax in h["projections"]:  # equal scale, yet no empty band beside the data
        inner = ax.get_position()
        cell = ax.get_subplotspec().get_position(fig)
        assert inner.width * inner.height > 0.9 * cell.width * cell.height
    assert len(h["axes_3d"].get_zticks()) <= 5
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
    fig, h = plot.deviation(run_2d)
    marks = [fig.axes[0].lines[run_2d.scenario.n], *h["bands"]]
    for mark in marks:
        assert (
            to_hex(mark.get_facecolor() if hasattr(mark, "get_facecolor") else mark.get_color())
            not in uav
        )
    plt.close(fig)


def _legend_names(ax) -> list[str]:
    return [t.get_text() for t in ax.get_legend().get_texts()]


def test_deviation_names_the_tolerance_band_only_where_it_can_be_seen(run_2d):
    fig, h = plot.deviation(run_2d)  # tol 0.01 against deviations of several metres
    assert h["bands"] == [] and not any("tolerance" in n for n in _legend_names(fig.axes[0]))
    assert "t_end" in _legend_names(fig.axes[0])
    plt.close(fig)
    sets = ["sim.t_max=0.05", "sim.tol=0.5"]
    wide = simulate(load_scenario(scenario_path("paper-4.3-bottom-open.yaml"), sets))
    fig, h = plot.deviation(wide)
    fig.canvas.draw()
    assert h["bands"] and "tolerance (±0.5)" in _legend_names(fig.axes[0])
    for band in h["bands"]:  # at least a few pixels tall
        assert band.get_window_extent().height >= 3
    plt.close(fig)


def test_titles_name_the_controller_a_reproduced_experiment_varies():
    sets = ["planner.controller.s=sign", "sim.t_max=0.005"]
    result = simulate(load_scenario(scenario_path("paper-4.1-group1.yaml"), sets))
    for make in (plot.trajectory, plot.deviation, plot.speed):
        fig, _ = make(result)
        assert "aapf (sign/linear)" in fig.axes[0].get_title(), make.__name__
        plt.close(fig)
    sets = ["planner.name=orca", "uavs.v_max=5", "uavs.radius=0.2"]
    assert plot.figures.run_label(load_scenario(scenario_path("paper-4.1-group1.yaml"), sets)) == (
        "paper-4.1-group1: orca"
    )


def test_report_names_the_paper_deviation_as_the_command_table_does(tmp_path):
    """``reproduce``'s table heads the published deviation ``paper V``; so does the report."""
    from swarmfield.studies.report import write_report

    header = write_report("table2", [], tmp_path, []).read_text(encoding="utf-8").splitlines()[2]
    columns = [c.strip() for c in header.strip("|").split("|")]
    assert "paper V" in columns and not any(c.startswith("paper V_") for c in columns)


def test_heat_map_numbers_are_large_and_fit_their_cells():
    import pyarrow as pa

    from swarmfield.plot.sweep import sweep_figure

    rows = [
        {"status": "goal_reached", "reached": True, "a": a, "b": b, "planner": "aapf",
         "t_end": 0.1 + a + 10 * b}
        for a in (1, 2, 3) for b in (1, 2, 3)
    ]  # fmt: skip
    fig = sweep_figure(pa.Table.from_pylist(rows), "a", "b", "t_end", "planner")
    fig.canvas.draw()
    ax = fig.axes[0]
    cell = ax.get_window_extent().width / 3
    for text in ax.texts:
        assert text.get_fontsize() >= 10
        assert text.get_window_extent().width < 0.9 * cell
    plt.close(fig)
    assert plot.sweep.cell_font(40, 40) == 6.0


def test_3d_axes_are_at_near_equal_scale_with_their_labels_on_their_own_panel(run_3d):
    fig, h = plot.trajectory_3d(run_3d)
    ax3 = h["axes_3d"]
    spans = np.array([np.ptp(getattr(ax3, f"get_{a}lim")()) for a in "xyz"])
    aspect = ax3.get_box_aspect()
    assert spans.min() < plot.figures.ASPECT_MIN * spans.max()  # a flat world: clamped
    expected = np.maximum(spans / spans.max(), plot.figures.ASPECT_MIN)
    np.testing.assert_allclose(aspect / aspect.max(), expected, rtol=1e-6)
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
    frames = plot.animate(run_2d, out, fps=10, speed=0.1)
    assert frames == len(plot.animate.__globals__["frame_times"](run_2d, 10, 0.1))
    assert frames == int(np.floor(run_2d.t[-1] / 0.1 * 10)) + 1
    assert out.stat().st_size > 1000
    if suffix == ".gif":
        with Image.open(out) as im:
            assert im.n_frames == frames


def test_animation_frame_is_labelled_with_the_clock_outside_the_data(run_2d, tmp_path, monkeypatch):
    closed = []
    close = plt.close
    monkeypatch.setattr(plt, "close", lambda fig: (closed.append(fig), close(fig)))
    plot.animate(run_2d, tmp_path / "run.gif", fps=10, speed=0.1)
    (fig,) = closed
    ax = fig.axes[0]
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("x", "y")
    assert "dsa-aapf (sat/fixed-time)" in ax.get_title()
    assert ax.get_title().endswith(f"t = {run_2d.t[-1]:.3f} s") and not ax.texts
    names = _legend_names(ax)
    assert names[0] == "UAV 1 (leader)" and "goal slots" in names
    fig.canvas.draw()
    assert _overlap(ax.get_legend().get_window_extent(), ax.get_window_extent()) == 0
    box, frame = ax.get_position(), fig.bbox_inches
    assert box.width * box.height > 0.55  # the axes fill most of the frame
    assert fig.get_tightbbox().width <= frame.width + 0.05  # and the legend stays in it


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
