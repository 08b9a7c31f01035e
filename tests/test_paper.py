"""The paper's experiments 4.1 and 4.2 with the shipped scenarios.

What we can honestly reach (see the README): Group 2 lands within 3 % of the paper's t_end;
Groups 1 and 3 are slower than published (ratios about 1.2-1.3 and 1.4-1.8), which the bounds
below state rather than hide.
"""

from __future__ import annotations

import pytest

from conftest import DATA
from swarmfield import paper
from swarmfield.reproduce import run_experiment, scenario_path
from swarmfield.scenario import load_scenario
from swarmfield.simulate import simulate

#: Bounds on ours / paper t_end per group: what this implementation reaches, stated.
RATIO_BOUNDS = {1: (1.0, 1.35), 2: (0.9, 1.1), 3: (1.2, 1.9)}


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
    assert row.paper == paper.TABLE2[group, s]
    lo, hi = RATIO_BOUNDS[group]
    assert lo <= row.ratio <= hi
    # The formation split round the obstacle and closed up again afterwards.
    assert row.summary["reformation_time"] is not None


@pytest.mark.parametrize("group", [1, 2, 3])
def test_shipped_time_steps_are_converged(table2, group):
    """Halving the scenario's dt changes t_end by less than 1 %."""
    path = scenario_path(f"paper-4.1-group{group}.yaml")
    dt = load_scenario(path).sim.dt
    fine = simulate(load_scenario(path, [f"sim.dt={dt / 2}"]))
    coarse = table2[f"group{group}-sat"].summary["t_end"]
    assert fine.t_end == pytest.approx(coarse, rel=0.01)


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
