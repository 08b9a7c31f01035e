"""The compiled escape (sa-apf, dsa-aapf) against the numpy specification: the same runs to
1e-9 and the same escape events, random draws included."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import SCENARIOS
from swarmfield.engine.compiled import loop as compiled
from swarmfield.engine.compiled.shapes import obstacle_arrays, segment_clear
from swarmfield.model.scenario import apply_overrides, load_scenario, scenario_from_dict
from swarmfield.studies.traps import trap_world

pytest.importorskip("numba", reason="the compiled engine needs numba (extra 'fast')")

from test_compiled import _identical, assert_same_run


def assert_same_events(fast, spec):
    """Both engines record the same events: every key, times and counts exactly, the
    real-valued ones (an escape's path, turn and trap, a route's length) to 1e-9."""
    reals = {"escape": ("path", "start_turn", "trap"), "route": ("length",)}
    assert len(fast.events) == len(spec.events)
    for a, b in zip(fast.events, spec.events, strict=True):
        assert a.keys() == b.keys()
        real = reals.get(a["kind"], ())
        for key in real:
            if a[key] is None or b[key] is None:
                assert a[key] is b[key] is None
            else:
                np.testing.assert_allclose(a[key], b[key], rtol=0, atol=1e-9)
        assert {k: v for k, v in a.items() if k not in real} == {
            k: v for k, v in b.items() if k not in real
        }


def assert_same_escape_run(scenario):
    fast, spec = assert_same_run(scenario)
    assert_same_events(fast, spec)
    return fast


ESCAPING = ["example-3d-trap", "paper-4.3-bottom-open", "paper-4.3-left-open"]


@pytest.mark.parametrize(
    "scenario",
    [*(scenario_from_dict(trap_world(0, index)[1]) for index in (0, 1, 2)),
     load_scenario(SCENARIOS / "example-3d-trap.yaml")],
    ids=["polygon", "boxes", "circles", "3d-boxes"],
)  # fmt: skip
@pytest.mark.parametrize("keep", [0.0, 0.1, 0.6])
def test_the_sight_line_kernel_gives_numpys_answers(scenario, keep, rng):
    """[`segment_clear`][swarmfield.engine.compiled.shapes.segment_clear] against
    [`World.segments_clear`][swarmfield.model.geometry.World.segments_clear] on segments around a
    trap, many of them meeting its walls (the exact test first) or grazing them."""
    world, d = scenario.world, scenario.dim
    lo, hi = world.bounds()
    start = rng.uniform(lo - 1.0, hi + 1.0, size=(600, d))
    end = start + rng.normal(scale=2.0, size=(600, d))
    end[:150] = start[:150] + rng.normal(scale=0.3, size=(150, d))
    obs = obstacle_arrays(scenario)
    cell, buf, here = (
        np.zeros(3, dtype=np.int64),
        np.zeros(world.n_obstacles, dtype=np.int64),
        np.zeros((1, d)),
    )
    fast = [
        segment_clear(p, q, keep, obs, cell, buf, here) for p, q in zip(start, end, strict=True)
    ]
    spec = world.segments_clear(start, end, keep)
    np.testing.assert_array_equal(fast, spec)
    assert 100 < spec.sum() < 500 and world.crossed(start, end).sum() > 100


@pytest.mark.parametrize("planner", ["sa-apf", "dsa-aapf"])
@pytest.mark.parametrize("name", ESCAPING)
def test_shipped_trap_scenarios_escape_the_same(name, planner):
    """The shipped scenarios with traps (2D and 3D, polygons and circles), with both escapes,
    to the same trajectory and the same escape events."""
    sc = load_scenario(SCENARIOS / f"{name}.yaml", [f"planner.name={planner}", "sim.t_max=0.4"])
    assert compiled.unsupported(sc) is None
    fast = assert_same_escape_run(sc)
    assert fast.events  # each of them escapes


@pytest.mark.parametrize("index", range(8))
def test_generated_trap_worlds_escape_the_same(index):
    """Seeded trap worlds of every construction (circles, rectangles, polygons): dsa-aapf to
    the goal, with the same escapes."""
    _, data = trap_world(seed=2, index=index)
    fast = assert_same_escape_run(scenario_from_dict(data))
    assert fast.status.value == "goal_reached" and fast.events


@pytest.mark.parametrize("index", range(3))
def test_random_escapes_draw_the_same_numbers(index):
    """sa-apf's random headings and Metropolis draws come from the same PCG64 stream."""
    _, data = trap_world(seed=2, index=index)
    data["planner"]["name"] = "sa-apf"
    data["sim"]["t_max"] = 0.5
    # the draws of a whole run: not ended by a stall, nor by a wall (without the guard, sa-apf
    # flies into one in world 1)
    data["sim"].update(stall=None, collision="record")
    fast = assert_same_escape_run(scenario_from_dict(data))
    assert sum(e["accepted"] for e in fast.events) > 0


ESCAPE_OPTIONS = [
    ["planner.escape.detection=stall"],
    ["planner.escape.follow=slot"],
    ["planner.escape.direction_rule=cross"],
    ["planner.escape.direction_rule=angles"],
    ["planner.escape.escape_test=angle"],
    ["planner.escape.step_mode=controller", "planner.escape.max_iterations=300"],
    ["planner.escape.suspend_links=blocked"],
    ["planner.escape.suspend_links=never"],
    ["planner.escape.energy=total"],
    ["planner.escape.with_repulsion=true"],
    ["planner.escape.slide=false"],
    ["planner.escape.stop_turning=true", "planner.escape.min_distance=1"],
    ["planner.escape.max_rotation=null", "planner.escape.start_turns=[30]"],
    ["planner.escape.window=0.02", "planner.escape.max_attempts=1"],
    ["planner.polygon_field=nearest"],
    ["planner.adaptive_gain=both", "uavs.v_max=40", "uavs.a_max=4000"],
    ["sim.min_clearance=null", "sim.max_step=null", "sim.record_every=5"],
    ["planner.separation={radius: 0.6, gain: 2}"],  # 4.3's coincident starts: golden angles
]


@pytest.mark.parametrize("options", ESCAPE_OPTIONS, ids=lambda o: ",".join(o))
def test_every_escape_option_runs_the_same(options):
    """Each escape setting on a polygon trap (paper 4.3 bottom-open) and a circle trap."""
    sc = load_scenario(SCENARIOS / "paper-4.3-bottom-open.yaml", [*options, "sim.t_max=0.4"])
    assert_same_escape_run(sc)
    _, data = trap_world(seed=2, index=1)
    assert_same_escape_run(scenario_from_dict(apply_overrides(data, options)))


def test_a_run_with_more_escapes_than_rows_makes_room(monkeypatch):
    monkeypatch.setattr(compiled, "FIRST_EVENT_ROWS", 1)
    _, data = trap_world(seed=2, index=0)
    data["planner"]["name"] = "sa-apf"
    data["sim"]["t_max"] = 0.5
    # the draws of a whole run: not ended by a stall, nor by a wall (without the guard, sa-apf
    # flies into one in world 1)
    data["sim"].update(stall=None, collision="record")
    fast = assert_same_escape_run(scenario_from_dict(data))
    assert len(fast.events) > 2


def test_a_batch_of_escaping_runs_equals_its_runs_one_by_one(monkeypatch):
    monkeypatch.setattr(compiled, "BATCH_PAUSE_UAV_STEPS", 50)  # pauses inside escapes
    scenarios = [scenario_from_dict(trap_world(seed=2, index=k)[1]) for k in range(4)]
    for sc, got in zip(scenarios, compiled.simulate_batch(scenarios), strict=True):
        alone = compiled.simulate_compiled(sc)
        _identical(got, alone)
        assert got.events == alone.events


@pytest.mark.parametrize("seed", [0, 1, 2**40 + 7])
def test_the_kernels_draw_numpys_random_numbers(seed):
    from swarmfield.engine.compiled.escape import rng_words, uniform

    words = rng_words(np.random.default_rng(seed))
    reference = np.random.default_rng(seed)
    drawn = np.array([uniform(words) for _ in range(2000)])
    expected = np.concatenate([reference.random(7), reference.random(1993)])
    np.testing.assert_array_equal(drawn, expected)
