"""The simulation loop: explicit Euler on ``dX/dt = u`` (eq. 1), the only loop in swarmfield.

Each step the planner is asked for velocities at the current positions; all UAVs move from the
same state. The run stops at the first of:

Moving obstacles are where they are at each step's time
(:meth:`~swarmfield.geometry.World.at`): the fields and the collision test use the step's start,
the guard and the segment test its end, so a moving obstacle that reaches a UAV between two
steps is seen at the next one (an obstacle thinner than its own displacement per step could
pass a UAV unseen).

* ``collision``: a UAV's body touches an obstacle (signed distance <= ``uavs.radius``), two
  bodies overlap (:mod:`swarmfield.collisions`), or a UAV's last step's
  segment passed through one (checked exactly, :meth:`~swarmfield.geometry.World.crossed`, for
  every step long enough to reach an obstacle, so no step tunnels through a thin wall unseen),
  unless ``sim.collision`` is ``record``, in which case entries are counted and the run goes on;
* ``goal_reached``: ``max_i ||X_i - X_gi|| < sim.tol``; ``t_end`` is that time;
* ``diverged``: a velocity or position is not finite, or a UAV is farther than
  :data:`BLOWUP_FACTOR` scene sizes from the scene;
* ``timeout``: ``t = sim.t_max``.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from swarmfield.collisions import BodyContacts
from swarmfield.geometry import World
from swarmfield.planners import make_planner
from swarmfield.result import Result, Status
from swarmfield.scenario import Scenario
from swarmfield.vehicle import Vehicle, limit_norm

#: A UAV farther than this many scene sizes outside the scene's bounding box has blown up.
BLOWUP_FACTOR = 100.0
#: Sphere-tracing iterations of the clearance guard per step.
GUARD_ITERATIONS = 32
#: How far below its floor the guard lets a UAV come in one step (so a UAV at its floor can
#: still move away: the room it has doubles with every sphere-tracing iteration).
GUARD_SLACK = 1e-9
#: ``progress`` is called this many times over ``t_max``.
PROGRESS_STEPS = 200


def describe_stop(reason: str, t: float, step: int, **detail: Any) -> tuple[Status, str]:
    """The status and message of a stop, for both engines.

    ``reason`` is ``obstacle`` (``uav``, 0-based, and ``how``), ``bodies`` (``pair``),
    ``goal``, ``timeout`` (``t_max``, ``deviation``), ``velocity`` or ``blew_up``.
    """
    if reason == "obstacle":
        return Status.COLLISION, f"UAV {detail['uav'] + 1} {detail['how']} an obstacle by t={t:.6g}"
    if reason == "bodies":
        i, j = detail["pair"]
        return Status.COLLISION, f"UAVs {i + 1} and {j + 1} overlap at t={t:.6g}"
    if reason == "goal":
        return Status.GOAL_REACHED, f"goal reached at t={t:.6g}"
    if reason == "timeout":
        return (
            Status.TIMEOUT,
            f"t_max={detail['t_max']:g} reached, deviation {detail['deviation']:.3g}",
        )
    if reason == "velocity":
        return Status.DIVERGED, f"non-finite velocity at step {step} (t={t:.6g})"
    return Status.DIVERGED, f"state blew up at step {step} (t={t:.6g})"


def scene_box(scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """The scenario's extent grown by :data:`BLOWUP_FACTOR` scene sizes, for blow-up tests."""
    lo, hi = scenario.extent()
    margin = BLOWUP_FACTOR * (float(np.max(hi - lo)) + 1.0)
    return lo - margin, hi + margin


def guard_steps(
    world: World, X: np.ndarray, dX: np.ndarray, clearance: np.ndarray, level: float | np.ndarray
) -> np.ndarray:
    """Shorten steps so no UAV comes closer than ``level`` to an obstacle on its way.

    Sphere tracing along each step: a UAV whose clearance is ``c`` can move ``c - floor`` in
    any direction without coming closer than ``floor``; it advances by that much, up to
    :data:`GUARD_ITERATIONS` times, and stops where it can no longer advance. The floor is
    ``level``, or the clearance at the start of the step for a UAV already closer (it may move
    along or away, not closer), less a slack of :data:`GUARD_SLACK` that lets it leave. The
    whole segment is checked, not just its end, so no step can pass through a thin wall, and a
    UAV that starts outside every obstacle stays outside, whatever its speed.
    """
    length = np.linalg.norm(dX, axis=1)
    floor = np.minimum(level, np.maximum(clearance, 0.0)) - GUARD_SLACK
    travelled = np.where(length <= clearance - floor, length, 0.0)
    active = np.flatnonzero(travelled < length)
    direction = dX[active] / length[active, None]
    for _ in range(GUARD_ITERATIONS):
        if active.size == 0:
            break
        here = X[active] + travelled[active, None] * direction
        room = world.clearance(here) - floor[active]
        moving = room > 1e-12 * (1.0 + length[active])
        travelled[active] = np.minimum(travelled[active] + np.maximum(room, 0.0), length[active])
        keep = moving & (travelled[active] < length[active])
        active, direction = active[keep], direction[keep]
    scale = np.divide(travelled, length, out=np.zeros_like(length), where=length > 0)
    return dX * scale[:, None]


def _tunnelled(world: World, X: np.ndarray, dX: np.ndarray, clearance: np.ndarray) -> np.ndarray:
    """``(n,)``: UAVs whose step passes through an obstacle but ends outside it (a step that
    ends inside is seen at the next step). Only steps longer than the UAV's clearance can reach
    an obstacle, so only those are tested; usually none is, which one comparison shows."""
    out = np.zeros(X.shape[0], dtype=bool)
    if world.n_obstacles == 0 or np.abs(dX).max() * np.sqrt(X.shape[1]) < clearance.min():
        return out
    reach = np.einsum("nd,nd->n", dX, dX) >= clearance * clearance
    long = np.flatnonzero(reach & (clearance > 0))
    if long.size:
        end = X[long] + dX[long]
        hit = world.crossed(X[long], end) & (world.clearance(end) > 0)
        out[long[hit]] = True
    return out


def simulate(scenario: Scenario, progress: Callable[[float], None] | None = None) -> Result:
    """Run a scenario to its stop, in the engine ``sim.engine`` names.

    ``numpy`` is this module's loop, the specification; ``compiled`` is
    :mod:`swarmfield.compiled` (the same steps, compiled; refused for what it does not
    cover); ``auto`` takes the compiled engine when it covers the scenario and numba is
    installed, else numpy. ``Result.engine`` says which ran.

    Parameters
    ----------
    scenario
        A validated scenario (:func:`swarmfield.scenario.load_scenario`).
    progress
        Called with the simulated time at every 1/200 of ``t_max`` (for progress bars).

    Returns
    -------
    Result
        The recorded run; identical for the same scenario and seed.
    """
    from swarmfield import compiled  # it builds on this module

    if compiled.chosen(scenario):
        return compiled.simulate_compiled(scenario, progress)
    return simulate_numpy(scenario, progress)


def simulate_batch(
    scenarios: Sequence[Scenario],
    on_result: Callable[[int, Result], None] | None = None,
) -> list[Result]:
    """Run many scenarios, each to the same :class:`Result` :func:`simulate` gives it.

    Those the compiled engine runs (:func:`swarmfield.compiled.chosen`) go together into one
    compiled batch (:func:`swarmfield.compiled.simulate_batch`, spread over the threads), the
    others one by one in numpy. ``on_result(i, result)`` is called as each result is ready:
    the batch's when it ends, then each numpy run's; the returned list is in input order.
    """
    from swarmfield import compiled

    results: list[Result | None] = [None] * len(scenarios)
    batch = [i for i, sc in enumerate(scenarios) if compiled.chosen(sc)]
    if batch:
        for i, result in zip(
            batch, compiled.simulate_batch([scenarios[i] for i in batch]), strict=True
        ):
            results[i] = result
            if on_result is not None:
                on_result(i, result)
    for i, sc in enumerate(scenarios):
        if results[i] is None:
            results[i] = simulate_numpy(sc)
            if on_result is not None:
                on_result(i, results[i])
    return results  # type: ignore[return-value]


def simulate_numpy(scenario: Scenario, progress: Callable[[float], None] | None = None) -> Result:
    """:func:`simulate` in the numpy engine, whatever ``sim.engine`` says."""
    wall0 = time.perf_counter()
    sim = scenario.sim
    planner = make_planner(scenario, np.random.default_rng(scenario.seed))
    lo, hi = scene_box(scenario)
    X = scenario.start.copy()
    n, d = X.shape
    max_steps = round(sim.t_max / sim.dt)
    frames = max_steps // sim.record_every + 2
    record = {
        "t": np.empty(frames),
        "X": np.empty((frames, n, d)),
        "u": np.empty((frames, n, d)),
        "force": np.empty((frames, n, d)),
        "goals": np.empty((frames, n, d)),
        "in_zone": np.empty((frames, n), dtype=bool),
    }
    kept = 0
    path = np.zeros(n)
    min_clearance = np.inf
    inside_before = np.zeros(n, dtype=bool)
    crossed = np.zeros(n, dtype=bool)
    collisions = 0
    bodies = BodyContacts(scenario.radius)
    vehicle = Vehicle(scenario)
    uav_collisions = 0
    diverged_step = None
    k = 0
    # Overflow and invalid values are not warnings on stderr: a non-finite velocity or
    # position ends the run as ``diverged`` with the step, below.
    with np.errstate(over="ignore", invalid="ignore", divide="ignore", under="ignore"):
        while True:
            t = round(k * sim.dt, 12)
            step = planner.step(t, X)
            velocity = vehicle.velocity(step.u)
            inside = step.clearance <= scenario.radius
            entered, pair = bodies.update(X)
            uav_collisions += entered
            collisions += int(np.count_nonzero(inside & ~inside_before))
            inside_before = inside
            min_clearance = min(min_clearance, float(step.clearance.min()))
            deviation = float(
                np.sqrt(np.max(np.einsum("nd,nd->n", X - step.goals, X - step.goals)))
            )

            status = None
            if (inside.any() or crossed.any()) and sim.collision == "stop":
                uav = int(np.argmax(inside | crossed))
                how = "entered" if inside[uav] else "passed through"
                status, message = describe_stop("obstacle", t, k, uav=uav, how=how)
            elif pair is not None and sim.collision == "stop":
                status, message = describe_stop("bodies", t, k, pair=pair)
            elif deviation < sim.tol:
                status, message = describe_stop("goal", t, k)
            elif k >= max_steps:
                status, message = describe_stop(
                    "timeout", t, k, t_max=sim.t_max, deviation=deviation
                )
            elif not np.isfinite(velocity).all():
                status, message = describe_stop("velocity", t, k)
                diverged_step = k

            if status is not None or k % sim.record_every == 0:
                for key, value in (
                    ("t", t),
                    ("X", X),
                    ("u", velocity),
                    ("force", step.force),
                    ("goals", step.goals),
                    ("in_zone", step.in_zone),
                ):
                    record[key][kept] = value
                kept += 1
            if status is not None:
                break

            dX = sim.dt * velocity
            if sim.max_step is not None:
                dX = limit_norm(dX, np.full(n, sim.max_step))
            # Steps are checked against the obstacles where they are when the step ends.
            ahead = scenario.world.at(round((k + 1) * sim.dt, 12))
            clearance = (
                step.clearance
                if not ahead.n_obstacles or not scenario.world.moving
                else ahead.clearance(X)
            )
            if sim.min_clearance is not None:
                level = sim.min_clearance + scenario.radius
                dX = guard_steps(ahead, X, dX, clearance, level)
            crossed = _tunnelled(ahead, X, dX, clearance)
            if crossed.any():  # the segment went inside: its clearance was 0 or less
                collisions += int(np.count_nonzero(crossed))
                min_clearance = min(min_clearance, 0.0)
            X = X + dX
            k += 1
            if (
                progress is not None
                and (PROGRESS_STEPS * k) // max_steps > (PROGRESS_STEPS * (k - 1)) // max_steps
            ):
                progress(k * sim.dt)
            if not (np.isfinite(X).all() and (X >= lo).all() and (X <= hi).all()):
                t = round(k * sim.dt, 12)
                status, message = describe_stop("blew_up", t, k)
                diverged_step = k
                break
            path += np.linalg.norm(dX, axis=1)

    return Result(
        scenario=scenario,
        **{key: value[:kept].copy() for key, value in record.items()},
        status=status,
        message=message,
        t_end=t,
        steps=k,
        path_length=path,
        min_obstacle_clearance=min_clearance,
        collisions=collisions,
        uav_collisions=uav_collisions,
        diverged_step=diverged_step,
        events=list(planner.events),
        wall_time_s=time.perf_counter() - wall0,
    )
