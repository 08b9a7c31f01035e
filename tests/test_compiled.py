"""The compiled engine against the numpy specification: same runs, to 1e-9."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import SCENARIOS
from swarmfield.engine.compiled import fields as compiled_fields
from swarmfield.engine.compiled import loop as compiled
from swarmfield.engine.compiled.shapes import GRID_ON, GRIDF
from swarmfield.engine.loop import simulate_numpy
from swarmfield.engine.simulate import simulate
from swarmfield.errors import ScenarioError
from swarmfield.method.fields.separation import separation
from swarmfield.model.bodies import pairs_within
from swarmfield.model.scenario import load_scenario, scenario_from_dict
from swarmfield.studies.traps import trap_world

pytest.importorskip("numba", reason="the compiled engine needs numba (extra 'fast')")

sys.path.insert(0, str(Path(__file__).parent.parent / "benchmarks"))
from scale import world

SHIPPED = sorted(p.stem for p in SCENARIOS.glob("*.yaml"))


#: ``orca`` on the 4.1 world, with the speed bound and the bodies it needs.
ORCA = ["planner.name=orca", "uavs.v_max=5", "uavs.radius=0.1"]


def assert_same_run(scenario):
    """The compiled run equals the numpy run: stop, counts, and every recorded array; returns
    both."""
    fast = compiled.simulate_compiled(scenario)
    spec = simulate_numpy(scenario)
    assert (fast.status, fast.message, fast.steps) == (spec.status, spec.message, spec.steps)
    assert (fast.collisions, fast.uav_collisions) == (spec.collisions, spec.uav_collisions)
    assert fast.diverged_step == spec.diverged_step
    np.testing.assert_array_equal(fast.t, spec.t)
    np.testing.assert_array_equal(fast.in_zone, spec.in_zone)
    for name in ("X", "u", "force", "goals", "path_length"):
        np.testing.assert_allclose(getattr(fast, name), getattr(spec, name), rtol=0, atol=1e-9)
    assert fast.min_obstacle_clearance == pytest.approx(spec.min_obstacle_clearance, abs=1e-9)
    return fast, spec


#: Runs in which a UAV chatters in a trap (no escape): there the flow is chaotic, and the
#: last-bit differences of numpy's vectorized ``pow`` from the C library's (which the compiled
#: code calls) grow by about 5 % a step, past 1e-9 after 1,000 to 13,000 steps. These are held
#: to 1e-9 over their first 0.09 s and to the same stop over the whole run.
CHAOTIC = {"example-3d-trap", "paper-4.3-bottom-open", "paper-4.3-left-open"}


@pytest.mark.parametrize("planner", ["apf", "aapf"])
@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_scenario_runs_the_same(name, planner):
    sets = [f"planner.name={planner}", "sim.t_max=3"]
    sc = load_scenario(SCENARIOS / f"{name}.yaml", sets)
    assert compiled.unsupported(sc) is None
    if planner == "aapf" and name in CHAOTIC:
        whole = (compiled.simulate_compiled(sc), simulate_numpy(sc))
        assert whole[0].status == whole[1].status and whole[0].steps == whole[1].steps
        sc = load_scenario(SCENARIOS / f"{name}.yaml", [*sets, "sim.t_max=0.09"])
    assert_same_run(sc)


BASE = SCENARIOS / "paper-4.2-complex.yaml"
OPTIONS = [
    *[
        [
            f"planner.controller.s={s}",
            f"planner.controller.phi={phi}",
            f"planner.controller.mode={m}",
        ]
        for s in ("sign", "sat", "smooth")
        for phi in ("linear", "finite-time", "fixed-time")
        for m in ("componentwise", "direction")
    ],
    ["planner.adaptive_gain=both"],
    ["planner.adaptive_gain=goal"],
    ["uavs.v_max=3"],
    ["uavs.v_max=[3, 4, 5, 6, 7]", "uavs.a_max=20"],
    ["sim.max_step=0.0005"],
    ["sim.min_clearance=0.3"],
    ["sim.collision=record", "planner.k_rep=0.01"],
    ["uavs.radius=0.6"],  # bodies overlap: a pair collision stops the run
    ["uavs.radius=0.6", "sim.collision=record"],
    ["sim.record_every=7"],
    ["uavs.radius=0.1", "planner.separation={radius: 0.5, gain: 1}"],
    ["sim.dt=0.02"],  # coarse: a step passes through an obstacle
    ["planner.k_att0=1e8", "sim.t_max=1"],  # blows up
]


@pytest.mark.parametrize("planner", ["apf", "aapf"])
@pytest.mark.parametrize("options", OPTIONS, ids=lambda o: ",".join(o))
def test_every_option_runs_the_same(options, planner):
    assert_same_run(load_scenario(BASE, [f"planner.name={planner}", *options]))


@pytest.mark.parametrize("d", [2, 3])
def test_the_separation_kernel_gives_numpys_forces(rng, d):
    """Random bodies, three of them at one point (the golden-angle directions), more pairs
    than the kernel's first room (it grows), and pairs beyond the radius."""
    side = 5.0 if d == 2 else 2.5
    X = rng.uniform(0, side, (300, d))
    X[9] = X[7] = X[5]
    X[0] = side + 0.6  # alone: farther from the rest than the radius plus two body radii
    radii = rng.uniform(0, 0.1, 300)
    fast = np.full_like(X, np.nan)
    compiled_fields.separation(X, radii, 0.5, 2.0, fast)
    spec = separation(X, radii, 0.5, 2.0)
    assert len(pairs_within(X, 0.5)[0]) > 4 * 300 and np.abs(spec[5]).max() > 1e15
    assert not fast[0].any() and not spec[0].any()
    np.testing.assert_allclose(fast, spec, rtol=1e-12, atol=0)


def test_stops_of_every_kind_are_exercised():
    """The option table reaches every stop the engine can report (so the table tests them)."""
    seen = set()
    for options in OPTIONS:
        r = compiled.simulate_compiled(load_scenario(BASE, ["planner.name=aapf", *options]))
        seen.add((r.status.value, r.message.split(" ")[1] if r.message[:3] == "UAV" else ""))
        seen.add(r.message.split(" at")[0] if r.diverged_step is not None else r.status.value)
    assert {"goal_reached", "collision", "timeout", "state blew up"} <= seen


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("planner", ["apf", "aapf"])
def test_seeded_random_worlds_run_the_same(seed, planner):
    data = world(20, 40, 50, seed=seed)
    data["planner"]["name"] = planner
    data["sim"]["t_max"] = 0.2
    assert_same_run(scenario_from_dict(data))


def test_a_circle_trap_without_escape_runs_the_same():
    _, data = trap_world(seed=3, index=3)  # 47 circles
    data["planner"]["name"] = "aapf"
    del data["planner"]["escape"]
    data["sim"]["t_max"] = 0.5
    assert_same_run(scenario_from_dict(data))


def test_progress_is_reported_where_the_numpy_loop_reports_it():
    sc = load_scenario(BASE, ["planner.name=aapf", "sim.t_max=0.0137", "sim.dt=1e-4"])
    fast, spec = [], []
    compiled.simulate_compiled(sc, progress=fast.append)
    simulate_numpy(sc, progress=spec.append)
    assert fast == spec and len(fast) > 0


def test_auto_picks_the_compiled_engine_only_where_it_can():
    sc = load_scenario(SCENARIOS / "paper-4.1-group1.yaml")
    assert sc.sim.engine == "auto" and compiled.unsupported(sc) is None
    assert simulate(sc).engine == "compiled"
    assert (
        simulate(load_scenario(SCENARIOS / "paper-4.1-group1.yaml", ["sim.engine=numpy"])).engine
        == "numpy"
    )
    orca = load_scenario(SCENARIOS / "paper-4.1-group1.yaml", ORCA)
    assert "orca is not compiled" in compiled.unsupported(orca) and not compiled.chosen(orca)
    moving = load_scenario(SCENARIOS / "example-moving.yaml", ["sim.t_max=0.01"])
    assert simulate(moving).engine == "compiled"
    trap = load_scenario(SCENARIOS / "example-3d-trap.yaml", ["sim.t_max=0.01"])
    assert simulate(trap).engine == "compiled"


@pytest.mark.parametrize(
    ("name", "sets", "reason"),
    [
        ("paper-4.1-group1.yaml", ORCA, "orca is not compiled"),
    ],
)
def test_compiled_engine_refuses_what_it_does_not_cover(name, sets, reason):
    refusal = rf"sim.engine: compiled cannot run this scenario: .*{reason}"
    with pytest.raises(ScenarioError, match=refusal):
        load_scenario(SCENARIOS / name, [*sets, "sim.engine=compiled"])


@pytest.mark.parametrize(
    "scenario",
    [
        ("paper-4.2-complex", ["planner.name=aapf"]),
        ("paper-4.2-complex", ["planner.name=apf", "sim.min_clearance=0.3", "sim.dt=0.002"]),
        ("example-3d", ["planner.name=apf"]),
        ("example-3d-trap", ["planner.name=apf", "sim.t_max=2"]),  # boxes
    ],
    ids=lambda s: f"{s[0]}:{','.join(s[1])}",
)
def test_grid_culled_runs_equal_the_numpy_runs(scenario, monkeypatch):
    """With every query culled, the kernel's grid (and numpy's k-d tree) fly the same run."""
    from swarmfield.model import geometry

    monkeypatch.setattr(geometry, "DENSE_PAIRS", 0)
    name, sets = scenario
    sc = load_scenario(SCENARIOS / f"{name}.yaml", sets)
    assert compiled.obstacle_arrays(sc)[GRIDF][GRID_ON] == 1.0  # the grid is in use
    assert_same_run(sc)


@pytest.mark.parametrize("seed", range(3))
def test_grid_culled_random_worlds_run_the_same(seed, monkeypatch):
    from swarmfield.model import geometry

    monkeypatch.setattr(geometry, "DENSE_PAIRS", 0)
    data = world(30, 300, 50, seed=seed)
    data["sim"]["t_max"] = 0.05
    # UAVs far outside the obstacles' grid take the dense clearance.
    data["uavs"]["start"][1] = [-500.0, 3.0]
    assert_same_run(scenario_from_dict(data))


def test_threads_change_nothing(monkeypatch):
    """The field computed in chunks of UAVs over the threads equals the one-thread run."""
    data = world(300, 400, 50, seed=4)
    data["sim"]["t_max"] = 0.02
    sc = scenario_from_dict(data)
    monkeypatch.setattr(compiled, "PARALLEL_FROM", 10**9)
    one = compiled.simulate_compiled(sc)
    monkeypatch.setattr(compiled, "PARALLEL_FROM", 0)
    many = compiled.simulate_compiled(sc)
    assert (one.status, one.steps) == (many.status, many.steps)
    for name in ("X", "u", "force", "path_length"):
        np.testing.assert_array_equal(getattr(many, name), getattr(one, name))


def test_an_empty_cache_is_told_apart(tmp_path):
    """``cached`` reads numba's cache index: False in a process with an empty cache folder."""
    code = "from swarmfield.engine.compiled import loop; print(loop.cached())"
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.stdout.strip() == "False"


def _identical(a, b):
    """Two results of the same kernel: equal bit for bit."""
    assert (a.status, a.message, a.steps, a.t_end) == (b.status, b.message, b.steps, b.t_end)
    assert (a.collisions, a.uav_collisions, a.diverged_step) == (
        b.collisions,
        b.uav_collisions,
        b.diverged_step,
    )
    assert a.min_obstacle_clearance == b.min_obstacle_clearance
    for name in ("t", "X", "u", "force", "goals", "in_zone", "path_length"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def _batch_scenarios():
    """Every shipped scenario under apf and aapf (short), and seeded forests of 3 to 12 UAVs:
    UAV counts, dimensions, moving obstacles and stops of every kind in one batch."""
    from swarmfield.studies.worlds import generate

    out = []
    for name in SHIPPED:
        for planner in ("apf", "aapf"):
            sets = [f"planner.name={planner}", "sim.t_max=0.3"]
            out.append(load_scenario(SCENARIOS / f"{name}.yaml", sets))
    for index, uavs in enumerate((3, 5, 8, 12)):
        data = generate("forest", 1, index, {"uavs": uavs, "density": 2})
        data["planner"]["name"] = "aapf"
        data["sim"]["t_max"] = 2.0
        out.append(scenario_from_dict(data))
    return out


def test_a_batch_gives_each_scenario_its_own_run():
    scenarios = _batch_scenarios()
    batch = compiled.simulate_batch(scenarios)
    assert len(batch) == len(scenarios)
    statuses = set()
    for sc, got in zip(scenarios, batch, strict=True):
        _identical(got, compiled.simulate_compiled(sc))
        statuses.add(got.status)
    assert len(statuses) >= 2  # some reach the goal, some stop otherwise: each on its own
    assert sum(r.wall_time_s for r in batch) > 0


def test_a_batch_paused_often_or_on_one_thread_is_the_same(monkeypatch):
    scenarios = _batch_scenarios()[:6]
    whole = compiled.simulate_batch(scenarios)
    monkeypatch.setattr(compiled, "BATCH_PAUSE_UAV_STEPS", 37)  # a pause every 3-37 steps
    seen: list[int] = []
    paused = compiled.simulate_batch(scenarios, progress=seen.append)
    for a, b in zip(whole, paused, strict=True):
        _identical(a, b)
    with compiled.one_thread():
        for a, b in zip(whole, compiled.simulate_batch(scenarios), strict=True):
            _identical(a, b)
    assert seen == list(range(1, len(scenarios) + 1))  # told as each run finishes


def test_runs_of_one_size_on_a_thread_share_no_recording():
    """A batch thread writes each run into its previous run's recording arrays (same
    size); every result still holds its own copy, equal to the run alone."""
    sets = ["sim.t_max=0.3"]
    scenarios = [
        load_scenario(SCENARIOS / "paper-4.2-complex.yaml", [*sets, f"planner.name={name}"])
        for name in ("apf", "aapf", "sa-apf", "dsa-aapf")
    ]
    with compiled.one_thread():
        batch = compiled.simulate_batch(scenarios)
    for k, (sc, got) in enumerate(zip(scenarios, batch, strict=True)):
        _identical(got, compiled.simulate_compiled(sc))
        for other in batch[k + 1 :]:
            assert not np.shares_memory(got.X, other.X)


def test_simulate_batch_mixes_engines_in_input_order():
    from swarmfield.engine.simulate import simulate_batch

    names = ["paper-4.1-group1", "example-moving", "example-open"]
    scenarios = [
        load_scenario(SCENARIOS / f"{n}.yaml", ["sim.t_max=0.05", f"sim.engine={engine}"])
        for n, engine in zip(names, ["auto", "numpy", "auto"], strict=True)
    ]
    assert [compiled.chosen(sc) for sc in scenarios] == [True, False, True]
    told: list[int] = []
    results = simulate_batch(scenarios, on_result=lambda i, r: told.append(i))
    assert sorted(told) == [0, 1, 2] and told[-1] == 1  # the compiled batch first
    for sc, got in zip(scenarios, results, strict=True):
        _identical(got, simulate(sc)) if got.engine == "numpy" else _identical(
            got, compiled.simulate_compiled(sc)
        )
    assert simulate_batch([]) == []


def test_a_batch_refuses_what_the_engine_does_not_compile():
    sc = load_scenario(SCENARIOS / "paper-4.1-group1.yaml", ORCA)
    with pytest.raises(ScenarioError, match="planner orca is not compiled"):
        compiled.simulate_batch([sc])


def test_ctrl_c_stops_a_batch_at_its_next_pause(monkeypatch):
    """A KeyboardInterrupt while the batch runs (here raised by the progress callback after
    the first finished run) stops the other threads at their next pause and propagates."""
    scenarios = _batch_scenarios()[:8]
    monkeypatch.setattr(compiled, "BATCH_PAUSE_UAV_STEPS", 5)

    def interrupt(done: int) -> None:
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        compiled.simulate_batch(scenarios, progress=interrupt)
