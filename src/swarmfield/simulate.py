"""The simulation loop: explicit Euler on ``dX/dt = u`` (eq. 1), the only loop in swarmfield.

Each step the planner is asked for velocities at the current positions; all UAVs move from the
same state. The run stops at the first of:

* ``collision``: a UAV is inside an obstacle (signed distance <= 0), unless ``sim.collision``
  is ``record``, in which case entries are counted and the run goes on;
* ``goal_reached``: ``max_i ||X_i - X_gi|| < sim.tol``; ``t_end`` is that time;
* ``diverged``: a velocity or position is not finite, or a UAV is farther than
  :data:`BLOWUP_FACTOR` scene sizes from the scene;
* ``timeout``: ``t = sim.t_max``.
"""

from __future__ import annotations

import time

import numpy as np

from swarmfield.planners import make_planner
from swarmfield.result import Result, Status
from swarmfield.scenario import Scenario

#: A UAV farther than this many scene sizes outside the scene's bounding box has blown up.
BLOWUP_FACTOR = 100.0
#: How many times the clearance guard halves a step before holding the UAV still.
GUARD_HALVINGS = 8


def _scene_box(scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """Bounding box of the starts, the goal slots and the obstacles, grown for blow-up tests."""
    f = scenario.formation_model
    points = np.vstack([scenario.start, f.goal - f.offsets])
    lo, hi = points.min(axis=0), points.max(axis=0)
    bounds = scenario.world.bounds()
    if bounds is not None:
        lo, hi = np.minimum(lo, bounds[0]), np.maximum(hi, bounds[1])
    margin = BLOWUP_FACTOR * (float(np.max(hi - lo)) + 1.0)
    return lo - margin, hi + margin


def _guard(scenario: Scenario, X: np.ndarray, dX: np.ndarray, clearance: np.ndarray) -> np.ndarray:
    """Shorten steps that would end closer than ``sim.min_clearance`` to an obstacle.

    A UAV whose step ends inside the guard distance and closer than it started has its step
    halved until it is outside, at most :data:`GUARD_HALVINGS` times, then held still.
    """
    guard = scenario.sim.min_clearance
    world = scenario.world
    dX = dX.copy()
    for _ in range(GUARD_HALVINGS):
        after = world.signed_distance(X + dX).min(axis=1)
        bad = (after < guard) & (after < clearance)
        if not bad.any():
            return dX
        dX[bad] *= 0.5
    after = world.signed_distance(X + dX).min(axis=1)
    dX[(after < guard) & (after < clearance)] = 0.0
    return dX


def simulate(scenario: Scenario) -> Result:
    """Run a scenario to its stop.

    Parameters
    ----------
    scenario
        A validated scenario (:func:`swarmfield.scenario.load_scenario`).

    Returns
    -------
    Result
        The recorded run; identical for the same scenario and seed.
    """
    wall0 = time.perf_counter()
    sim = scenario.sim
    planner = make_planner(scenario, np.random.default_rng(scenario.seed))
    lo, hi = _scene_box(scenario)
    X = scenario.start.copy()
    n = X.shape[0]
    max_steps = round(sim.t_max / sim.dt)
    frames: dict[str, list[np.ndarray]] = {k: [] for k in ("t", "X", "u", "force", "goals", "zone")}
    path = np.zeros(n)
    min_clearance = np.inf
    inside_before = np.zeros(n, dtype=bool)
    collisions = 0
    diverged_step = None
    k = 0
    while True:
        t = round(k * sim.dt, 12)
        step = planner.step(t, X)
        inside = step.clearance <= 0
        collisions += int(np.count_nonzero(inside & ~inside_before))
        inside_before = inside
        min_clearance = min(min_clearance, float(step.clearance.min()))
        deviation = float(np.sqrt(np.max(np.einsum("nd,nd->n", X - step.goals, X - step.goals))))

        status = None
        if inside.any() and sim.collision == "stop":
            uav = int(np.argmax(inside))
            status, message = Status.COLLISION, f"UAV {uav + 1} entered an obstacle at t={t:.6g}"
        elif deviation < sim.tol:
            status, message = Status.GOAL_REACHED, f"goal reached at t={t:.6g}"
        elif k >= max_steps:
            status, message = (
                Status.TIMEOUT,
                f"t_max={sim.t_max:g} reached, deviation {deviation:.3g}",
            )
        elif not np.isfinite(step.u).all():
            status, message = Status.DIVERGED, f"non-finite velocity at step {k} (t={t:.6g})"
            diverged_step = k

        if status is not None or k % sim.record_every == 0:
            for key, value in (
                ("t", t),
                ("X", X),
                ("u", step.u),
                ("force", step.force),
                ("goals", step.goals),
                ("zone", step.in_zone),
            ):
                frames[key].append(value)
        if status is not None:
            break

        dX = sim.dt * step.u
        if sim.max_step is not None:
            norm = np.linalg.norm(dX, axis=1, keepdims=True)
            dX *= np.minimum(1.0, sim.max_step / np.maximum(norm, 1e-300))
        if sim.min_clearance is not None:
            dX = _guard(scenario, X, dX, step.clearance)
        X = X + dX
        k += 1
        if not (np.isfinite(X).all() and (X >= lo).all() and (X <= hi).all()):
            t = round(k * sim.dt, 12)
            status, message = Status.DIVERGED, f"state blew up at step {k} (t={t:.6g})"
            diverged_step = k
            break
        path += np.linalg.norm(dX, axis=1)

    return Result(
        scenario=scenario,
        t=np.array(frames["t"], dtype=float),
        X=np.array(frames["X"]),
        u=np.array(frames["u"]),
        force=np.array(frames["force"]),
        goals=np.array(frames["goals"]),
        in_zone=np.array(frames["zone"], dtype=bool),
        status=status,
        message=message,
        t_end=t,
        steps=k,
        path_length=path,
        min_obstacle_clearance=min_clearance,
        collisions=collisions,
        diverged_step=diverged_step,
        events=list(planner.events),
        wall_time_s=time.perf_counter() - wall0,
    )
