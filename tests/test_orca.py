"""ORCA through pyrvo: refusals, the missing extra, and flights a user would check: a head-on
swap without collisions, the speed bound, and the same outputs as every other planner."""

from __future__ import annotations

import copy
import json
import re
import sys

import numpy as np
import pytest

from conftest import SCENARIOS
from swarmfield.engine.simulate import simulate
from swarmfield.errors import MissingExtraError, ScenarioError, install_command
from swarmfield.io.yamlio import read_yaml
from swarmfield.model.scenario import load_scenario, scenario_from_dict
from swarmfield.results.result import Status

pytest.importorskip("pyrvo", reason="planner orca needs the peers extra (pyrvo)")

MOVING = read_yaml(SCENARIOS / "example-moving.yaml")


def _swap(n_pairs: int = 3) -> dict:
    """UAVs on a circle each flying to the opposite point: every path crosses the centre."""
    angles = np.linspace(0, 2 * np.pi, 2 * n_pairs, endpoint=False)
    start = np.column_stack([np.cos(angles), np.sin(angles)]) * 6
    return {
        "sim": {"dt": 0.02, "t_max": 20, "tol": 0.05},
        "uavs": {"start": start.round(9).tolist(), "radius": 0.3, "v_max": 2},
        # Every UAV its own leader-less slot: offsets put slot i at -start_i.
        "formation": {
            "goal": (-start[0]).round(9).tolist(),
            "offsets": (start - start[0]).round(9).tolist(),
            "edges": [[1, k] for k in range(2, 2 * n_pairs + 1)],
        },
        "planner": {"name": "orca"},
    }


def test_refusals_are_one_line_naming_the_field():
    data = copy.deepcopy(MOVING)
    data["planner"]["name"] = "orca"
    del data["uavs"]["v_max"]
    with pytest.raises(ScenarioError, match=r"^scenario: uavs\.v_max: planner orca needs"):
        scenario_from_dict(data)
    data = copy.deepcopy(MOVING)
    data["planner"]["name"] = "orca"
    data["obstacles"] = [{"box": {"min": [10, 4], "max": [12, 6]}, "motion": {"velocity": [0, -1]}}]
    with pytest.raises(ScenarioError, match=r"obstacles\[0\]\.motion: planner orca moves circles"):
        scenario_from_dict(data)
    data = copy.deepcopy(MOVING)
    data["planner"]["name"] = "orca"
    data["uavs"]["radius"] = 0
    with pytest.raises(ScenarioError, match=r"uavs\.radius: planner orca needs bodies"):
        scenario_from_dict(data)
    three = read_yaml(SCENARIOS / "example-3d.yaml")
    three["planner"]["name"] = "orca"
    three["uavs"]["v_max"] = 5
    with pytest.raises(ScenarioError, match="orca is 2D only"):
        scenario_from_dict(three)


def test_a_missing_pyrvo_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "pyrvo", None)  # import pyrvo now raises ImportError
    sc = scenario_from_dict(_swap())
    with pytest.raises(MissingExtraError, match=re.escape(install_command("peers"))):
        simulate(sc)


def test_head_on_swap_reaches_every_slot_without_touching():
    r = simulate(scenario_from_dict(_swap()))
    assert r.status is Status.GOAL_REACHED
    assert r.uav_collisions == 0 and r.collisions == 0
    sc = r.scenario
    gaps = np.linalg.norm(r.X[:, :, None] - r.X[:, None], axis=-1) + np.eye(sc.n) * 1e9
    assert gaps.min() > 2 * 0.3  # bodies never overlap, checked again from the recording
    assert gaps.min() < 1.0  # and they did meet: the swap was a real conflict
    speed = np.linalg.norm(r.u, axis=-1)
    assert speed.max() <= 2 * (1 + 1e-6)


def test_alone_in_free_space_orca_flies_its_preferred_velocity():
    data = _swap(1)
    data["uavs"]["start"] = [[0, 0], [0, 50]]
    data["formation"] = {"goal": [10, 0], "offsets": [[0, 0], [0, -50]], "edges": [[1, 2]]}
    r = simulate(scenario_from_dict(data))
    # Straight at v_max until the last approach_time * v_max, then slowing down.
    np.testing.assert_allclose(r.u[1:10, 0], [[2, 0]] * 9, atol=1e-9)
    assert r.status is Status.GOAL_REACHED
    assert r.path_length[0] == pytest.approx(10, abs=0.06)


def test_orca_passes_a_static_circle_and_writes_what_every_planner_writes(tmp_path):
    data = copy.deepcopy(MOVING)
    data["planner"]["name"] = "orca"
    data["obstacles"] = [{"circle": {"center": [15, 0.3], "radius": 1.5}}]
    r = simulate(scenario_from_dict(data))
    assert r.collisions == 0
    assert r.scenario.world.signed_distance(r.X.reshape(-1, 2)).min() > 0.2 - 1e-6
    r.save(tmp_path / "orca")
    other = simulate(load_scenario(SCENARIOS / "example-moving.yaml"))
    other.save(tmp_path / "field")
    keys = set(json.loads((tmp_path / "orca" / "summary.json").read_text()))
    assert keys == set(json.loads((tmp_path / "field" / "summary.json").read_text()))
