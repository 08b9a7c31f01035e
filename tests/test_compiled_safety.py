"""The safety filter, the ``stalled`` stop and the ``caught`` escapes in the compiled engine,
against the numpy specification, to 1e-9."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import SCENARIOS
from swarmfield.engine.compiled import loop as compiled
from swarmfield.engine.compiled import safety as guard
from swarmfield.method.safety import programme_scratch, project
from swarmfield.model.scenario import load_scenario, scenario_from_dict
from swarmfield.studies.traps import trap_world
from swarmfield.studies.worlds import generate

pytest.importorskip("numba", reason="the compiled engine needs numba (extra 'fast')")

from test_compiled import assert_same_run


def _same_events(scenario):
    fast, spec = assert_same_run(scenario)
    assert fast.events == spec.events
    return fast, spec


def test_the_compiled_programme_is_numpys_on_random_programmes(rng):
    """The compiled programme against the same code run by Python on random programmes in 2D
    and 3D, with and without a speed bound, feasible and not: the same velocity to the bit."""
    tried = infeasible = 0
    for _ in range(400):
        d = int(rng.integers(2, 4))
        k = int(rng.integers(0, 9))
        A, b = rng.normal(size=(k, d)), rng.normal(size=k)
        u0 = 3 * rng.normal(size=d)
        v_max = float(rng.uniform(0.5, 3)) if rng.random() < 0.6 else np.inf
        spec, ok = project(u0, A, b, v_max)
        vw, sq, rows = programme_scratch(d)
        out = np.full(d, np.nan)
        fast_ok = guard.project(u0, A, b, k, v_max, vw, sq, rows, out)
        assert fast_ok == ok
        np.testing.assert_array_equal(out, spec)
        tried += 1
        infeasible += not ok
    assert tried == 400 and 0 < infeasible < 200


def _world(family, index, seed, params=None, **sets):
    data = generate(family, seed, index, params)
    for key, value in sets.items():
        section, name = key.split("__")
        data[section][name] = value
    return data


@pytest.mark.parametrize(
    ("family", "index", "t_max"),
    [
        ("forest", 1, 4.0),
        ("corridor", 2, 4.0),
        ("polygons", 0, 4.0),
        ("moving", 1, 4.0),
        ("forest3d", 0, 2.0),
    ],
)
def test_family_worlds_with_the_filter_run_the_same(family, index, t_max):
    """World families (their defaults: bodies, speed and acceleration bounds, safety on,
    guard off) in both engines, events included."""
    data = _world(family, index, 5, sim__t_max=t_max, sim__collision="record")
    assert data["planner"]["safety"] == {} and "min_clearance" not in data["sim"]
    _same_events(scenario_from_dict(data))


def test_a_trap_world_with_bodies_escapes_and_filter_runs_the_same():
    _, data = trap_world(seed=3, index=3)
    data["planner"]["safety"] = {}
    data["uavs"]["radius"] = 0.15
    data["sim"]["t_max"] = 0.4
    fast, _ = _same_events(scenario_from_dict(data))
    assert any(e["kind"] == "escape" for e in fast.events)


@pytest.mark.parametrize(
    "sets",
    [
        ["uavs.radius=0.3", "uavs.v_max=4"],
        ["uavs.radius=0.3", "uavs.v_max=4", "uavs.a_max=8"],
        ["uavs.radius=0.3", "planner.safety={gamma: 20, margin: 0.2, reach: 2}"],
        ["uavs.radius=0.3", "uavs.v_max=4", "planner.safety={max_barriers: 2}"],
    ],
    ids=lambda s: ",".join(s),
)
def test_every_filter_option_runs_the_same(sets):
    base = ["sim.t_max=0.6", "sim.collision=record", "planner.safety={}"]
    _same_events(load_scenario(SCENARIOS / "paper-4.2-complex.yaml", [*base, *sets]))


def test_grid_culled_runs_with_the_filter_equal_the_numpy_runs(monkeypatch):
    """Every obstacle query culled: the filter gathers its rings of grid cells."""
    from swarmfield.model import geometry

    monkeypatch.setattr(geometry, "DENSE_PAIRS", 0)
    data = _world("forest", 3, 5, sim__t_max=3.0, sim__collision="record")
    sc = scenario_from_dict(data)
    assert compiled.obstacle_arrays(sc)[-2][-1] == 1.0  # the grid is in use
    _same_events(sc)


def test_infeasible_stretches_are_the_same_events_and_outgrow_the_first_rows():
    """70 UAVs in a row, each squeezed between two closing circles: each is infeasible once,
    more events than the kernel's first room (it grows)."""
    n = 70
    start = [[3.0 * i, 0.0] for i in range(n)]
    circles = [
        {"circle": {"center": [3.0 * i + side * 1.5, 0.0], "radius": 1.0},
         "motion": {"velocity": [-side * 2.0, 0.0]}}
        for i in range(n) for side in (-1, 1)
    ]  # fmt: skip
    data = {
        "sim": {"dt": 0.01, "t_max": 0.3, "tol": 1e-6, "collision": "record", "stall": None},
        "uavs": {"start": start, "radius": 0.2, "v_max": 4.0},
        "formation": {
            "goal": [0.0, 5.0],
            "offsets": [[-3.0 * i, 0.0] for i in range(n)],
            "edges": [[i, i + 1] for i in range(1, n)],
        },
        "obstacles": circles,
        "planner": {"name": "apf", "k_rep": 0, "safety": {"gamma": 10}},
    }
    fast, _ = _same_events(scenario_from_dict(data))
    kinds = [e["kind"] for e in fast.events]
    assert kinds.count("safety_infeasible") > compiled.FIRST_EVENT_ROWS


def test_a_stall_stops_both_engines_alike():
    """apf in the left-open U (no escape): the leader sits in the minimum, and the run ends as
    ``stalled`` a quarter of ``t_max`` after its last progress, naming it."""
    sc = load_scenario(SCENARIOS / "paper-4.3-left-open.yaml", ["planner.name=apf"])
    _, spec = assert_same_run(sc)
    assert spec.status == "stalled" and spec.t_end < sc.sim.t_max
    assert "UAV 1 at (" in spec.message or "UAVs 1 at (" in spec.message


def test_an_escape_that_does_not_leave_its_trap_is_caught_in_both_engines():
    """A forest world whose escapes end (the way to the target clear) a few centimetres from
    where they began: ``caught``, counted as failures, alike in both engines. Guidance off
    and the paper's componentwise controller: on a route the escape rests."""
    data = _world("forest", 13, 7, sim__t_max=12.0, planner__guidance=None)
    data["planner"]["controller"]["mode"] = "componentwise"
    _, spec = _same_events(scenario_from_dict(data))
    outcomes = {e["outcome"] for e in spec.events if e["kind"] == "escape"}
    assert "caught" in outcomes


@pytest.mark.parametrize("a_max", [None, 8.0])
def test_hundreds_of_uavs_filtered_on_the_threads_run_the_same(a_max):
    """From ``PARALLEL_FROM`` UAVs on the filter runs in chunks on the threads: 300 UAVs among
    circles and each other, each chunk alone, the same run as numpy's to 1e-9."""
    rng = np.random.default_rng(11)
    n = compiled.PARALLEL_FROM + 44
    grid = np.stack(np.meshgrid(np.arange(18), np.arange(17)), -1).reshape(-1, 2)[:n]
    start = 2.3 * grid + rng.uniform(-0.4, 0.4, size=(n, 2))  # no two starts within 1.4
    circles = rng.uniform(0, 40, size=(150, 2))  # none within 0.7 of a start
    circles = circles[np.min(np.linalg.norm(circles[:, None] - start[None], axis=2), 1) > 0.7]
    uavs = {"start": start.tolist(), "radius": 0.1, "v_max": 4.0}
    if a_max is not None:
        uavs["a_max"] = a_max
    data = {
        "sim": {"dt": 0.01, "t_max": 0.5, "collision": "record"},
        "uavs": uavs,
        "formation": {
            "goal": [200.0, 20.0],
            "offsets": (start[0] - start).tolist(),
            "edges": [[i, i + 1] for i in range(1, n)],
        },
        "obstacles": [{"circle": {"center": c, "radius": 0.3}} for c in circles.tolist()],
        "planner": {"name": "aapf", "rho0": 2.0, "safety": {}},
    }
    sc = scenario_from_dict(data)
    fast, _ = _same_events(sc)
    assert fast.steps == 50
