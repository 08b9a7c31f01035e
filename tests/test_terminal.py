"""What a user reads in a terminal: tables that fit 80 and 200 columns, one overwrite rule for
every command that writes, usage lines with the arguments' names, did-you-mean hints, plain
listings and plurals."""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from swarmfield.cli import app
from swarmfield.cli.app import console, runs_table
from swarmfield.io.yamlio import dump_yaml
from swarmfield.studies.reproduce import scenario_path

runner = CliRunner()
GROUP3 = str(scenario_path("paper-4.1-group3.yaml"))
#: The cheapest bench: one trap world, two planners, 0.05 s of flight.
BENCH = ["bench", "traps", "--n", "1", "--planners", "apf,dsa-aapf", "-j", "1"]
BENCH += ["--set", "sim.t_max=0.05"]
#: A cheap sweep: 2 trap worlds x 2 gains x 2 planners, 0.04 s of flight.
SWEEP = {
    "name": "small",
    "world": {"family": "traps", "worlds": 2, "seed": 3, "params": {"uavs": 3}},
    "planners": ["apf", "dsa-aapf"],
    "grid": {"planner.k_rep": [2, 4]},
    "set": ["sim.t_max=0.04"],
}


#: Characters rich draws a table's frame with (the lines of a table hold one at least).
FRAME = set("┏┓┗┛┃━┡┩│─╇┼┳┻╋┠┨┯┷└┘┌┐├┤┬┴")


def widest(text: str) -> int:
    """The widest line of the tables in ``text``; lines of plain text are left whole for the
    terminal to wrap (a path stays one line)."""
    return max(len(line) for line in text.splitlines() if FRAME & set(line))


@pytest.fixture(scope="module")
def sweep_dir(tmp_path_factory):
    root = tmp_path_factory.mktemp("sweep")
    (root / "small.yaml").write_text(dump_yaml(SWEEP), encoding="utf-8")
    res = runner.invoke(app, ["sweep", str(root / "small.yaml"), "--out", str(root / "out")])
    assert res.exit_code == 0, res.output
    return root / "out"


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "run"
    res = runner.invoke(app, ["run", GROUP3, "-q", "--out", str(out), "--set", "sim.t_max=0.02"])
    assert res.exit_code == 1, res.output  # too short to reach the goal
    return out


@pytest.mark.parametrize("columns", [80, 200])
def test_the_bench_table_fits_the_terminal_with_its_key_figures(columns):
    res = runner.invoke(app, BENCH, env={"COLUMNS": str(columns)})
    assert res.exit_code == 0, res.output
    assert widest(res.output) <= columns
    for figure in ("planner", "reached", "hits", "t_end (s)", "ratio", "dsa-aapf", "0/1 (0.0 %)"):
        assert figure in res.output
    # the whole table where there is room, else the key columns and what was left out
    assert "1 trap world, seed 0" in res.output
    shortened = "not shown: leader path, worst UAV's ratio (--wide shows them)" in res.output
    assert shortened == (columns == 80) and "worst UAV's" in res.output


def test_wide_keeps_every_column_in_a_narrow_terminal():
    res = runner.invoke(app, [*BENCH, "--wide"], env={"COLUMNS": "80"})
    assert res.exit_code == 0 and "worst UAV's" in res.output and "leader" in res.output
    assert "--wide shows them" not in res.output and widest(res.output) > 80


@pytest.mark.parametrize("columns", [80, 200])
def test_sweep_tables_fit_the_terminal(sweep_dir, columns):
    by = "planner,planner.k_rep,world_index"
    res = runner.invoke(
        app, ["sweep-table", str(sweep_dir), "--by", by], env={"COLUMNS": str(columns)}
    )
    assert res.exit_code == 0, res.output
    assert widest(res.output) <= columns and "8 runs" in res.output
    assert res.output.count("apf") >= 4 and "0/1" in res.output


@pytest.mark.parametrize("columns", [80, 200])
def test_the_compare_table_fits_the_terminal(monkeypatch, columns):
    monkeypatch.setenv("COLUMNS", str(columns))
    row = {
        "runs": 20,
        "refused": 0,
        "reached": 19,
        "success_rate": 0.95,
        "collisions": 0,
        "uav_collisions": 1,
        **dict.fromkeys(("t_end_median", "path_median", "ratio_median"), 1.23456),
        **dict.fromkeys(("t_end_p90", "path_p90", "ratio_p90", "worst_ratio_median"), 12.3456),
    }
    summary = [{"world": w, "variant": "dsa-aapf+cruise", **row} for w in ("crossing", "traps")]
    with console.capture() as shown:
        console.print(runs_table("a title", summary, ("world", "variant")))
    text = shown.get()
    assert widest(text) <= columns and "19/20" in text and "crossing" in text
    assert columns == 80 or "dsa-aapf+cruise" in text


@pytest.mark.parametrize("columns", [80, 200])
def test_the_reproduce_table_fits_the_terminal(monkeypatch, columns):
    from swarmfield.studies import paper
    from swarmfield.studies.reproduce import EXPERIMENTS, Case

    path = scenario_path("paper-4.3-left-open.yaml")
    published = paper.ESCAPE["left-open"]
    cases = [Case("apf", path, ["planner.name=apf", "sim.t_max=0.05"], published, expected=False)]
    monkeypatch.setitem(EXPERIMENTS, "escape", lambda: iter(cases))
    res = runner.invoke(app, ["reproduce", "escape"], env={"COLUMNS": str(columns)})
    assert res.exit_code == 0, res.output
    assert widest(res.output) <= columns
    assert all(word in res.output for word in ("apf", "status", "paper", "error", "escapes"))


def test_view_animate_and_plot_refuse_an_existing_file_without_force(run_dir):
    for args, made in (
        (["view", str(run_dir), "--frames", "2"], run_dir / "replay.html"),
        (["animate", str(run_dir), "--fps", "1"], run_dir / "run.gif"),
        (["plot", str(run_dir)], run_dir / "trajectory.png"),
    ):
        res = runner.invoke(app, args)
        assert res.exit_code == 0, res.output
        before = made.stat().st_mtime_ns
        res = runner.invoke(app, args)
        assert res.exit_code == 2 and "exists; add --force to replace it" in res.output
        assert made.stat().st_mtime_ns == before
        res = runner.invoke(app, [*args, "--force"])
        assert res.exit_code == 0, res.output


def test_field_refuses_an_existing_file_without_force(tmp_path):
    out = tmp_path / "field.png"
    out.write_bytes(b"mine")
    args = ["field", GROUP3, "--out", str(out), "--resolution", "20"]
    res = runner.invoke(app, args)
    assert res.exit_code == 2 and "exists; add --force" in res.output
    assert out.read_bytes() == b"mine"
    res = runner.invoke(app, [*args, "--force"])
    assert res.exit_code == 0 and out.read_bytes() != b"mine"


def test_bench_world_never_replaces_a_scenario_silently(tmp_path):
    out = tmp_path / "mine.yaml"
    res = runner.invoke(app, ["bench", "world", "0", "1", "--out", str(out)])
    assert res.exit_code == 0, res.output
    # a readable line, and the flow-style lists of the shipped scenarios
    assert "generated trap world 1 of seed 0: construction=" in res.output
    assert "{'" not in res.output and "- - " not in out.read_text()
    assert "  start: [[" in out.read_text()
    out.write_text(out.read_text() + "# edited\n", encoding="utf-8")
    res = runner.invoke(app, ["bench", "world", "0", "2", "--out", str(out)])
    assert res.exit_code == 2 and "exists; add --force" in res.output
    assert out.read_text().endswith("# edited\n")
    res = runner.invoke(app, ["bench", "world", "0", "2", "--out", str(out), "--force"])
    assert res.exit_code == 0 and "trap world 2" in out.read_text()


def test_sweep_plot_refuses_an_existing_figure_and_says_where_it_misleads(sweep_dir, tmp_path):
    out = tmp_path / "heat.png"
    args = ["sweep-plot", str(sweep_dir), "--x", "planner.k_rep", "--y", "planner"]
    res = runner.invoke(app, [*args, "--out", str(out)])
    assert res.exit_code == 0, res.output
    lines = res.output.splitlines()
    assert any(line.startswith("warning: --y planner is a text column") for line in lines)
    assert any(line.startswith("warning: 4 of 8 heat-map cells hold no run") for line in lines)
    res = runner.invoke(app, [*args, "--out", str(out)])
    assert res.exit_code == 2 and "exists; add --force" in res.output


@pytest.mark.parametrize(
    ("args", "hint"),
    [
        (
            ["sweep-table", "{sweep}", "--by", "plannr"],
            "unknown column 'plannr' (did you mean 'planner'?)",
        ),
        (["sweep-plot", "{sweep}", "--x", "planer.k_rep"], "(did you mean 'planner.k_rep'?)"),
        (
            ["sweep-plot", "{sweep}", "--x", "planner.k_rep", "--metric", "t_ed"],
            "(did you mean 't_end'?)",
        ),
        (["bench", "world", "0", "1", "--family", "forrest"], "(did you mean 'forest'?)"),
        (["bench", "traps", "--planners", "orcaa"], "(did you mean 'orca'?)"),
        (["compare", "--variants", "dsa-aapf+sepp"], "(did you mean 'dsa-aapf+sep'?)"),
        (["reproduce", "tabel2"], "(did you mean 'table2'?)"),
    ],
)
def test_every_choice_option_has_a_did_you_mean_hint(sweep_dir, tmp_path, args, hint):
    args = [str(sweep_dir) if a == "{sweep}" else a for a in args]
    res = runner.invoke(app, args, env={"COLUMNS": "200"})
    assert res.exit_code == 2 and hint in res.output, res.output
    assert len(res.output.strip().splitlines()) == 1


def test_sweep_plot_lists_only_the_metrics_it_accepts(sweep_dir):
    args = ["sweep-plot", str(sweep_dir), "--x", "planner.k_rep", "--metric", "status"]
    res = runner.invoke(app, args)
    assert res.exit_code == 2 and "column 'status' is not numeric" in res.output
    accepted = res.output.split("one of ", 1)[1]
    assert "'t_end'" in accepted and "'planner'" not in accepted and "'engine'" not in accepted


def test_usage_lines_name_the_arguments():
    commands = [c.name or c.callback.__name__ for c in app.registered_commands]
    commands += ["bench traps", "bench world"]
    for name in commands:
        res = runner.invoke(app, [*name.split(), "--help"], env={"COLUMNS": "200"})
        usage = next(line for line in res.output.splitlines() if "Usage:" in line)
        assert "{" not in usage, usage
    res = runner.invoke(app, ["bench", "world", "--help"], env={"COLUMNS": "200"})
    assert "bench world [OPTIONS] SEED INDEX" in res.output


def test_help_paragraphs_do_not_break_mid_sentence():
    res = runner.invoke(app, ["compare", "--help"], env={"COLUMNS": "200"})
    assert "(with and without separation, and under the cruise controller) and orca" in res.output


def test_planners_reads_as_text_in_80_columns():
    res = runner.invoke(app, ["planners"], env={"COLUMNS": "80"})
    lines = res.output.splitlines()
    assert res.exit_code == 0 and max(map(len, lines)) <= 80 and "`" not in res.output
    assert all(
        line.startswith("  ")
        for line in lines
        if line.split()[0] not in ("apf", "aapf", "sa-apf", "dsa-aapf", "orca")
    )


def test_a_bench_with_nothing_flown_says_why_and_exits_2():
    res = runner.invoke(app, ["bench", "traps", "--n", "2", "--planners", "orca", "-j", "1"])
    assert res.exit_code == 2
    assert "orca cannot fly 2 of 2 worlds, e.g. trap world 0" in res.output
    assert "overrides" not in res.output and "(0.0 %)" not in res.output
    assert "error: nothing was flown: all 2 runs were refused" in res.output


def test_counts_are_singular_for_one(tmp_path):
    res = runner.invoke(app, [*BENCH[:5], "apf", *BENCH[6:], "--out", str(tmp_path / "b")])
    assert res.exit_code == 0 and "(1 row)" in res.output
    res = runner.invoke(app, ["validate", GROUP3])
    assert "1 obstacle," in res.output
