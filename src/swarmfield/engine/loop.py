"""The numpy loop: explicit Euler on ``dX/dt = u`` (eq. 1), the specification of every run.

Each step the planner is asked for velocities at the current positions; all UAVs move from the
same state. The compiled engine ([`swarmfield.engine.compiled`][]) takes the same steps and is
tested against this loop. The run stops at the first of:

* ``collision``: a UAV's body touches an obstacle (signed distance <= ``uavs.radius``), two
  bodies overlap ([`swarmfield.model.bodies`][]), or a UAV's last step's segment passed through
  one (checked exactly, [`crossed`][swarmfield.model.geometry.World.crossed], for every step
  long enough to reach an obstacle, so no step tunnels through a thin wall unseen), unless
  ``sim.collision`` is ``record``, in which case entries are counted and the run goes on;
* ``goal_reached``: ``max_i ||X_i - X_gi|| < sim.tol``; ``t_end`` is that time;
* ``stalled`` (with ``sim.stall``, on by default): every UAV not yet within ``sim.tol`` of its
  final slot has stopped closing on it ([`Stall`][]);
* ``diverged``: a velocity or position is not finite, or a UAV is farther than
  `BLOWUP_FACTOR` scene sizes from the scene;
* ``timeout``: ``t = sim.t_max``.

Moving obstacles are where they are at each step's time
([`at`][swarmfield.model.geometry.World.at]): the fields and the collision test use the step's
start, the guard and the segment test its end, so a moving obstacle that reaches a UAV between
two steps is seen at the next one (an obstacle thinner than its own displacement per step could
pass a UAV unseen).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from swarmfield.method.planners import make_planner
from swarmfield.method.safety import SafetyFilter
from swarmfield.model.bodies import BodyContacts
from swarmfield.model.geometry import World
from swarmfield.model.scenario import Scenario
from swarmfield.model.vehicle import Vehicle, limit_norm
from swarmfield.results.result import Result, Status

#: A UAV farther than this many scene sizes outside the scene's bounding box has blown up.
BLOWUP_FACTOR = 100.0
#: Sphere-tracing iterations of the clearance guard per step.
GUARD_ITERATIONS = 32
#: How far below its floor the guard lets a UAV come in one step (so a UAV at its floor can
#: still move away: the room it has doubles with every sphere-tracing iteration).
GUARD_SLACK = 1e-9
#: ``progress`` is called this many times over ``t_max``.
PROGRESS_STEPS = 200


#: Most stalled UAVs a stop's message names with their positions.
STALL_NAMED = 4


class Stall:
    """``sim.stall``: each UAV's distance beyond ``sim.tol`` to its final slot (the goal less
    its offset, ``X_g1 - D_i``: where it ends, not the target that moves with the leader) at
    its last progress (``mark``) and the step of that progress (``since``); the compiled
    engine keeps the same two arrays.

    A UAV progresses at a step where that distance is at most ``fraction`` of its ``mark``, or
    at most its mark less ``share`` of the distance at step 0 (``start``); the mark is then
    the distance, at least 0 (a UAV within ``tol`` progresses while it stays there). The run
    stalls where every UAV farther than ``tol`` has not progressed for ``window`` steps.
    """

    def __init__(self, scenario: Scenario) -> None:
        spec, sim = scenario.sim.stall, scenario.sim
        self.on = spec is not None
        self.fraction = 0.0 if spec is None else spec.fraction
        self.share = 0.0 if spec is None else spec.share
        self.window = stall_window(scenario)
        self.tol = sim.tol
        self.final = final_slots(scenario)
        self.mark = np.full(scenario.n, np.inf)
        self.since = np.zeros(scenario.n, dtype=np.int64)
        self.start = np.zeros(scenario.n)

    def stalled(self, k: int, X: np.ndarray) -> bool:
        """Record step ``k``'s positions ``X``; whether the run has stalled."""
        if not self.on:
            return False
        gap = np.sqrt(np.einsum("nd,nd->n", X - self.final, X - self.final)) - self.tol
        if k == 0:
            self.start = np.maximum(gap, 0.0)
        better = (gap <= self.fraction * self.mark) | (gap <= self.mark - self.share * self.start)
        self.mark[better] = np.maximum(gap[better], 0.0)
        self.since[better] = k
        away = gap > 0
        return bool(away.any() and (k - self.since[away] >= self.window).all())


def final_slots(scenario: Scenario) -> np.ndarray:
    """``(n, d)``: where each UAV ends, the goal less its offset (``X_g1 - D_i``)."""
    f = scenario.formation_model
    return f.goal[None, :] - f.offsets


def stall_window(scenario: Scenario) -> int:
    """``sim.stall.window`` in steps (-1 off). When it is not given: a quarter of ``t_max``
    and, with ``uavs.v_max``, no less than the time to fly twice ``share`` of the farthest
    UAV's distance to its final slot at the lowest ``v_max``, after reaching that speed at the
    lowest ``a_max`` (so a short run is not taken as stalled while it gets under way)."""
    spec, sim = scenario.sim.stall, scenario.sim
    if spec is None:
        return -1
    window = spec.window
    if window is None:
        window = sim.t_max / 4
        v_max, a_max = scenario.limit("v_max"), scenario.limit("a_max")
        if v_max is not None:
            gap = scenario.start - final_slots(scenario)
            far = float(np.sqrt(np.einsum("nd,nd->n", gap, gap)).max())
            speed = float(v_max.min())
            under_way = 2.0 * spec.share * far / speed
            if a_max is not None:
                under_way += speed / float(a_max.min())
            window = max(window, under_way)
    return max(1, round(window / sim.dt))


def stalled_uavs(X: np.ndarray, final: np.ndarray, tol: float) -> str:
    """The UAVs farther than ``tol`` from their final slots at a stall, and where they are, as a
    message's words (1-based; the first `STALL_NAMED` with their positions)."""
    away = np.flatnonzero(np.sqrt(np.einsum("nd,nd->n", X - final, X - final)) - tol > 0)
    where = ", ".join(
        f"{i + 1} at ({', '.join(f'{x:.3g}' for x in X[i])})" for i in away[:STALL_NAMED]
    )
    more = f" and {away.size - STALL_NAMED} more" if away.size > STALL_NAMED else ""
    return f"UAV{'s' if away.size > 1 else ''} {where}{more}"


def describe_stop(reason: str, t: float, step: int, **detail: Any) -> tuple[Status, str]:
    """The status and message of a stop, for both engines.

    ``reason`` is ``obstacle`` (``uav``, 0-based, and ``how``), ``bodies`` (``pair``),
    ``goal``, ``stalled`` (``uavs``, the words of [`stalled_uavs`][], and ``window`` in
    seconds), ``timeout`` (``t_max``, ``deviation``), ``velocity`` or ``blew_up``.
    """
    if reason == "obstacle":
        return Status.COLLISION, f"UAV {detail['uav'] + 1} {detail['how']} an obstacle by t={t:.6g}"
    if reason == "bodies":
        i, j = detail["pair"]
        return Status.COLLISION, f"UAVs {i + 1} and {j + 1} overlap at t={t:.6g}"
    if reason == "goal":
        return Status.GOAL_REACHED, f"goal reached at t={t:.6g}"
    if reason == "stalled":
        return (
            Status.STALLED,
            f"stalled at t={t:.6g}: no progress toward the goal for {detail['window']:.3g} s; "
            f"{detail['uavs']}",
        )
    if reason == "timeout":
        return (
            Status.TIMEOUT,
            f"t_max={detail['t_max']:g} reached, deviation {detail['deviation']:.3g}",
        )
    if reason == "velocity":
        return Status.DIVERGED, f"non-finite velocity at step {step} (t={t:.6g})"
    return Status.DIVERGED, f"state blew up at step {step} (t={t:.6g})"


def scene_box(scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """The scenario's extent grown by `BLOWUP_FACTOR` scene sizes, for blow-up tests."""
    lo, hi = scenario.extent()
    margin = BLOWUP_FACTOR * (float(np.max(hi - lo)) + 1.0)
    return lo - margin, hi + margin


def guard_steps(
    world: World, X: np.ndarray, dX: np.ndarray, clearance: np.ndarray, level: float | np.ndarray
) -> np.ndarray:
    """Shorten steps so no UAV comes closer than ``level`` to an obstacle on its way.

    Sphere tracing along each step: a UAV whose clearance is ``c`` can move ``c - floor`` in
    any direction without coming closer than ``floor``; it advances by that much, up to
    `GUARD_ITERATIONS` times, and stops where it can no longer advance. The floor is
    ``level``, or the clearance at the start of the step for a UAV already closer (it may move
    along or away, not closer), less a slack of `GUARD_SLACK` that lets it leave. The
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


def simulate_numpy(scenario: Scenario, progress: Callable[[float], None] | None = None) -> Result:
    """Run ``scenario`` to its stop in this loop, whatever ``sim.engine`` says (see
    [`swarmfield.engine.simulate.simulate`][] for the parameters)."""
    wall0 = time.perf_counter()
    sim = scenario.sim
    planner = make_planner(scenario, np.random.default_rng(scenario.seed))
    safety = None if scenario.planner.safety is None else SafetyFilter(scenario)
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
    stall = Stall(scenario)
    vehicle = Vehicle(scenario)
    uav_collisions = 0
    diverged_step = None
    k = 0
    # Overflow and invalid values are not warnings on stderr: a non-finite velocity or
    # position ends the run as ``diverged`` with the step, below.
    with np.errstate(over="ignore", invalid="ignore", divide="ignore", under="ignore"):
        while True:
            t = round(k * sim.dt, 12)
            # The planner sees the obstacles where they are now; the loop measures the clearance
            # itself, so no planner can hide a collision.
            planner.world = here = scenario.world.at(t)
            clearance = here.clearance(X)
            step = planner.step(t, X)
            command = step.u if safety is None else safety.filter(t, X, step.u)
            velocity = vehicle.velocity(command)
            inside = clearance <= scenario.radius
            entered, pair = bodies.update(X)
            uav_collisions += entered
            collisions += int(np.count_nonzero(inside & ~inside_before))
            inside_before = inside
            min_clearance = min(min_clearance, float(clearance.min()))
            deviation = float(
                np.sqrt(np.max(np.einsum("nd,nd->n", X - step.goals, X - step.goals)))
            )
            stalled = stall.stalled(k, X)

            status = None
            if (inside.any() or crossed.any()) and sim.collision == "stop":
                uav = int(np.argmax(inside | crossed))
                how = "entered" if inside[uav] else "passed through"
                status, message = describe_stop("obstacle", t, k, uav=uav, how=how)
            elif pair is not None and sim.collision == "stop":
                status, message = describe_stop("bodies", t, k, pair=pair)
            elif deviation < sim.tol:
                status, message = describe_stop("goal", t, k)
            elif stalled:
                uavs = stalled_uavs(X, stall.final, sim.tol)
                window = stall.window * sim.dt
                status, message = describe_stop("stalled", t, k, uavs=uavs, window=window)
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
            if ahead.n_obstacles and scenario.world.moving:
                clearance = ahead.clearance(X)
            if sim.min_clearance is not None:
                level = sim.min_clearance + scenario.radius
                dX = guard_steps(ahead, X, dX, clearance, level)
            if k % sim.record_every == 0:  # the frame keeps the velocity flown, not commanded
                short = np.any(dX != sim.dt * velocity, axis=1)
                record["u"][kept - 1, short] = dX[short] / sim.dt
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
        events=list(planner.events)
        + ([] if planner.guide is None else planner.guide.events)
        + ([] if safety is None else safety.events),
        wall_time_s=time.perf_counter() - wall0,
    )
