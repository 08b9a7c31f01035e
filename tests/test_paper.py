"""The paper's experiments 4.1 and 4.2 with the shipped scenarios.

At the paper's time step (5e-4) and with eq. 18's gain on the goal term only, every Table 2
run lands within 10 % of the published t_end. At a tenth of the step the runs still reach the
goal; only Group 3's smooth variant moves by more than 6 % (see docs/reproduction.md).
"""

from __future__ import annotations

import pytest

from conftest import DATA
from swarmfield.engine.simulate import simulate
from swarmfield.model.scenario import load_scenario
from swarmfield.studies import paper
from swarmfield.studies.reproduce import run_experiment, scenario_path

#: Largest relative t_end error against the paper at the paper's time step.
PAPER_TOLERANCE = 0.10


@pytest.fixture(scope="module")
def table2():
    return {row.label: row for row in run_experiment("table2")}


@pytest.mark.parametrize("group", [1, 2, 3])
@pytest.mark.parametrize("s", ["sign", "sat", "smooth"])
def test_table2_runs_reach_the_goal_without_collisions(table2, group, s):
    row = table2[f"group{group}-{s}"]
    assert row.summary["status"] == "goal_reached"
    assert row.summary["collisions"] == 0
    assert row.summary["min_obstacle_clearance"] > 0.3
    assert row.summary["dt"] == 5e-4
    assert row.paper == paper.TABLE2[group, s]
    assert abs(row.error) <= PAPER_TOLERANCE
    # The formation split round the obstacle and closed up again afterwards.
    assert row.summary["reformation_time"] is not None


@pytest.mark.parametrize("group", [1, 2, 3])
@pytest.mark.parametrize("s", ["sign", "sat", "smooth"])
def test_converged_runs_reach_the_goal_close_to_the_paper_step(table2, group, s):
    """At dt / 10 every run still reaches the goal without collision, and t_end moves by less
    than 6 %, except Group 3 smooth, whose 5e-4 run is 21 % slower than its converged value
    (docs/reproduction.md says so)."""
    row = table2[f"group{group}-{s}"]
    fine = row.converged
    assert fine["dt"] == pytest.approx(5e-5)
    assert fine["status"] == "goal_reached" and fine["collisions"] == 0
    if (group, s) != (3, "smooth"):
        assert fine["t_end"] == pytest.approx(row.summary["t_end"], rel=0.06)


def test_gain_on_both_terms_is_the_slower_reading(table2):
    """eq. 18's gain on the consensus term too (``adaptive_gain: both``) leaves Group 3 far
    slower than the paper: the measurement behind the default."""
    path = scenario_path("paper-4.1-group3.yaml")
    r = simulate(load_scenario(path, ["planner.adaptive_gain=both", "sim.dt=1e-4"]))
    assert r.reached
    assert r.t_end / paper.TABLE2[3, "sat"].t_end > 1.4
    assert table2["group3-sat"].error < 0.1


def test_complex_environment_reaches_the_goal():
    (row,) = run_experiment("complex")
    assert row.summary["status"] == "goal_reached" and row.summary["collisions"] == 0
    sc = load_scenario(scenario_path("paper-4.2-complex.yaml"))
    assert sc.world.n_obstacles >= 8


def test_3d_example_reaches_its_goal():
    r = simulate(load_scenario(scenario_path("example-3d.yaml")))
    assert r.status.value == "goal_reached" and r.collisions == 0
    assert r.X.shape[2] == 3
    assert r.in_zone.any()  # the spheres were in the way


def test_issue_example_runs_as_written():
    r = simulate(load_scenario(DATA / "issue-example.yaml"))
    assert r.status.value == "goal_reached" and r.collisions == 0
