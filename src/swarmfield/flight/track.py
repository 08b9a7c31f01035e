"""A run's paths flown by a multirotor model under its geometric controller (``swarmfield track``).

Each UAV's recorded path is the reference of one rotorpy ``Multirotor`` (rigid body, four
rotors with first-order motor lag, rotor drag, parasitic drag and translational lift) flown by
rotorpy's ``SE3Control``, the geometric tracking controller of Lee, Leok and McClamroch (2010),
both unchanged. Needs the ``flight`` extra (rotorpy).

The reference. The planned positions, in metres (``scale`` metres per scenario unit; time is
not scaled), are sampled at `RATE` on the run's clock from four smoothing widths before its
start (the vehicle hovers at the start) to its end, and smoothed by a Gaussian of `SMOOTHING`
seconds (past its end a path goes on at its last recorded velocity). The planner's
velocities are piecewise constant and its accelerations steps, which no rigid body follows;
the smoothed path has the continuous velocity, acceleration, jerk and snap a flat-output
reference needs (central differences of the smoothed positions, so the derivatives belong to
one path; for a run recorded at every step the velocity is the recorded velocity smoothed
alike). A 2D run is flown at a constant altitude (the flight level, ``z = 0`` in the flown
positions; the model has no ground). The controller's acceleration feed-forward is the
reference's plus the aerodynamic force rotorpy's model gives a level vehicle at hover rotor
speed flying the reference velocity (``drag_feedforward``): without it the controller, which
has no integral action, trails its reference by the drag (0.18 m RMS on a straight line at
3 m/s, against 0.01 m with it), an error of the controller, not of the plan.

The vehicle and its controller step together at `RATE`, each step integrated by rotorpy
(``scipy.integrate.solve_ivp``, RK45) under constant rotor commands; the UAVs fly on a
process pool. Heading is held at zero.

What is measured. The flown positions against the planned ones at every sample from the
run's start (``rms_error``, ``max_error``: horizontal in 2D, whose altitude error is
``max_altitude_error``), and the flown paths by the tests the simulation applies
([`path_figures`][]). A reference the vehicle cannot follow is reported, per UAV and in one
[`TrackingWarning`][swarmfield.errors.TrackingWarning]: rotor commands beyond the rotors'
range at any step, a reference whose thrust direction tilts more than `TILT_LIMIT` degrees
or whose thrust exceeds the rotors', or a vehicle that leaves control (farther than
`LOST_DISTANCE` from its reference, faster than `LOST_SPEED`, spinning faster than
`LOST_SPIN`: rotorpy's own limits), which is then stopped and held where it was.
"""

from __future__ import annotations

import importlib
import math
import os
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.ndimage import gaussian_filter1d

from swarmfield.errors import OptionError, TrackingWarning, missing_extra
from swarmfield.io.folders import staged
from swarmfield.io.workers import run_pool
from swarmfield.model.bodies import BodyContacts
from swarmfield.results.flown import FLOWN_FILE
from swarmfield.results.metrics import uav_separation
from swarmfield.results.result import strict_json

if TYPE_CHECKING:
    from swarmfield.model.scenario import Scenario
    from swarmfield.results.result import Result

#: The vehicle models ``--model`` names: rotorpy's parameter module and the airframe it holds.
MODELS = {"quadrotor": ("rotorpy.vehicles.hummingbird_params", "AscTec Hummingbird")}
#: Control and sampling rate, Hz (rotorpy's default simulation rate).
RATE = 100.0
#: Standard deviation of the Gaussian that smooths the planned path, seconds: chosen on the
#: family worlds of seed 31 and checked on those of seed 41 (``docs/flight.md``); at 0.1 the
#: planners' acceleration swings drive rotors to their limits.
SMOOTHING = 0.2
#: Largest tilt of the reference's thrust direction, degrees (PX4's ``MPC_TILTMAX_AIR``
#: default).
TILT_LIMIT = 45.0
#: A vehicle this far from its reference (m), this fast (m/s) or spinning this fast (rad/s)
#: has left control (rotorpy's ``simulate`` stops there too).
LOST_DISTANCE, LOST_SPEED, LOST_SPIN = 20.0, 100.0, 100.0
#: Gravity, m/s^2, as rotorpy's vehicle has it.
GRAVITY = 9.81
#: The files of a track folder (and `FLOWN_FILE`).
SUMMARY, FIGURE = "summary.json", "track.png"
#: Most UAVs a warning names.
NAMED = 4


def vehicle_params(model: str) -> dict[str, Any]:
    """rotorpy's parameters of the vehicle ``model`` (a name of `MODELS`).

    Raises
    ------
    OptionError
        An unknown model.
    MissingExtraError
        rotorpy is not installed.
    """
    if model not in MODELS:
        raise OptionError(f"--model: unknown {model!r}, expected one of {list(MODELS)}")
    try:
        module = importlib.import_module(MODELS[model][0])
    except ImportError:
        raise missing_extra("swarmfield track needs rotorpy", "flight") from None
    return dict(module.quad_params)


def hover_speed(params: dict[str, Any]) -> float:
    """Rotor speed (rad/s) at which the rotors together carry the vehicle's weight."""
    return math.sqrt(params["mass"] * GRAVITY / (params["num_rotors"] * params["k_eta"]))


def describe_vehicle(model: str) -> dict[str, Any]:
    """The vehicle and controller figures ``summary.json`` states (SI units)."""
    p = vehicle_params(model)
    from rotorpy.controllers.quadrotor_control import SE3Control

    gains = SE3Control(p)
    rotors = p["num_rotors"]
    most = rotors * p["k_eta"] * p["rotor_speed_max"] ** 2
    return {
        "model": model,
        "airframe": f"{MODELS[model][1]} ({MODELS[model][0]})",
        "mass_kg": p["mass"],
        "inertia_kg_m2": [p["Ixx"], p["Iyy"], p["Izz"]],
        "arm_m": round(float(np.linalg.norm(next(iter(p["rotor_pos"].values())))), 6),
        "rotors": rotors,
        "rotor_speed_range_rad_s": [p["rotor_speed_min"], p["rotor_speed_max"]],
        "hover_rotor_speed_rad_s": hover_speed(p),
        "thrust_to_weight": most / (p["mass"] * GRAVITY),
        "motor_time_constant_s": p["tau_m"],
        "drag": {k: p[k] for k in ("c_Dx", "c_Dy", "c_Dz", "k_d", "k_z", "k_h")},
        "controller": {
            "name": "rotorpy SE3Control",
            "kp_pos": gains.kp_pos.tolist(),
            "kd_pos": gains.kd_pos.tolist(),
            "kp_att": float(gains.kp_att),
            "kd_att": float(gains.kd_att),
        },
    }


def _positive(option: str, value: float, unit: str) -> None:
    if not (np.isfinite(value) and value > 0):
        raise OptionError(f"{option}: must be a positive number of {unit}, got {value:g}")


@dataclass(frozen=True)
class Reference:
    """What each UAV is asked to fly, sampled from four smoothing widths before the run's
    start (hovering at the start) to its end.

    Attributes
    ----------
    t
        ``(K,)`` sample times, seconds on the run's clock.
    planned
        ``(K, n, 3)`` the planned positions, metres (a 2D run's at ``z = 0``).
    x, v, a, j, s
        ``(K, n, 3)`` the smoothed path and its first four derivatives (m, m/s, m/s^2,
        m/s^3, m/s^4).
    """

    t: np.ndarray
    planned: np.ndarray
    x: np.ndarray
    v: np.ndarray
    a: np.ndarray
    j: np.ndarray
    s: np.ndarray


def reference(
    result: Result, scale: float = 1.0, rate: float = RATE, smoothing: float = SMOOTHING
) -> Reference:
    """The reference of every UAV of ``result``: its path in metres, ``scale`` metres per
    scenario unit, sampled at ``rate`` Hz and smoothed by a Gaussian of ``smoothing`` seconds
    (see the module's "The reference").

    Raises
    ------
    OptionError
        A scale, rate or smoothing that is not positive, or a run that never moved.
    """
    _positive("--scale", scale, "metres per scenario unit")
    _positive("rate", rate, "Hz")
    _positive("--smoothing", smoothing, "seconds")
    t_end = float(result.t[-1])
    if t_end <= 0:
        raise OptionError(f"the run lasted {t_end:g} s: there is no path to fly")
    lead = math.ceil(4 * smoothing * rate)
    t = np.arange(-lead, math.floor(t_end * rate + 1e-9) + 1) / rate
    frames, n, d = result.X.shape
    columns = result.X.reshape(frames, n * d).T
    planned = np.stack([np.interp(t, result.t, c) for c in columns], axis=1).reshape(-1, n, d)
    planned = planned * scale
    # Past the end the path goes on at its last velocity (a run may stop while moving), and
    # far enough that neither the kernel nor the differences see the end of the samples.
    ahead = planned[-1] + np.arange(1, lead + 5)[:, None, None] * (result.u[-1] * scale / rate)
    padded = np.concatenate([planned, ahead])
    if d == 2:
        planned, padded = (np.concatenate([p, np.zeros((len(p), n, 1))], axis=2)
                           for p in (planned, padded))  # fmt: skip
    path = [gaussian_filter1d(padded, smoothing * rate, axis=0, mode="nearest")]
    for _ in range(4):
        path.append(np.gradient(path[-1], 1.0 / rate, axis=0))
    return Reference(t, planned, *(p[: len(t)] for p in path))


@dataclass(frozen=True)
class _Job:
    """One UAV's flight: its reference ``(K, 3)`` each, and how to fly it."""

    model: str
    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    a: np.ndarray
    j: np.ndarray
    s: np.ndarray
    drag_feedforward: bool


def _drag(vehicle: Any, params: dict[str, Any], v: np.ndarray) -> np.ndarray:
    """``(K, 3)``: the aerodynamic force per unit mass on a level vehicle at hover rotor
    speed flying at the velocities ``v`` in still air (rotorpy's own wrench)."""
    rotors = params["num_rotors"]
    speeds = np.full(rotors, hover_speed(params))
    lift = rotors * params["k_eta"] * speeds[0] ** 2
    force = np.array([vehicle.compute_body_wrench(np.zeros(3), speeds, vk)[0] for vk in v])
    force[:, 2] -= lift
    return force / params["mass"]


def _lost(state: dict[str, np.ndarray], target: np.ndarray) -> bool:
    if not all(np.isfinite(state[k]).all() for k in ("x", "v", "w")):
        return True
    return bool(
        np.linalg.norm(state["x"] - target) > LOST_DISTANCE
        or np.linalg.norm(state["v"]) > LOST_SPEED
        or np.linalg.norm(state["w"]) > LOST_SPIN
    )


def _fly(job: _Job) -> dict[str, Any]:
    """Fly one UAV's reference; its states at every sample and what it could not follow."""
    from rotorpy.controllers.quadrotor_control import SE3Control
    from rotorpy.vehicles.multirotor import Multirotor

    params = vehicle_params(job.model)
    rotors = params["num_rotors"]
    state = {
        "x": job.x[0].copy(),
        "v": job.v[0].copy(),
        "q": np.array([0.0, 0.0, 0.0, 1.0]),
        "w": np.zeros(3),
        "wind": np.zeros(3),
        "rotor_speeds": np.full(rotors, hover_speed(params)),
    }
    vehicle = Multirotor(params, initial_state=state, control_abstraction="cmd_motor_speeds")
    controller = SE3Control(params)
    push = job.a - _drag(vehicle, params, job.v) if job.drag_feedforward else job.a
    low, high = params["rotor_speed_min"], params["rotor_speed_max"]
    K = len(job.t)
    h = float(job.t[1] - job.t[0])
    out = {
        "position": np.empty((K, 3)),
        "velocity": np.empty((K, 3)),
        "attitude": np.empty((K, 4)),
        "rotor_speeds": np.empty((K, rotors)),
    }
    saturated, lost_at = 0, None
    for k in range(K):
        for key, name in (("position", "x"), ("velocity", "v"), ("attitude", "q")):
            out[key][k] = state[name]
        out["rotor_speeds"][k] = state["rotor_speeds"]
        if k == K - 1:
            break
        flat = {
            "x": job.x[k],
            "x_dot": job.v[k],
            "x_ddot": push[k],
            "x_dddot": job.j[k],
            "x_ddddot": job.s[k],
            "yaw": 0.0,
            "yaw_dot": 0.0,
        }
        control = controller.update(float(job.t[k]), state, flat)
        command = control["cmd_motor_speeds"]
        saturated += bool(np.any((command < low) | (command > high)))
        state = vehicle.step(state, control, h)
        if _lost(state, job.x[k + 1]):
            lost_at = float(job.t[k + 1])
            for values in out.values():
                values[k + 1 :] = values[k]
            break
    thrust = push + np.array([0.0, 0.0, GRAVITY])
    size = np.linalg.norm(thrust, axis=1)
    turn = np.cross(thrust, np.gradient(thrust, h, axis=0))
    return {
        **out,
        "rotor_saturation": saturated / max(K - 1, 1),
        "lost_at": lost_at,
        "reference_tilt_deg": float(np.degrees(np.arccos(thrust[:, 2] / size)).max()),
        "reference_rate_deg_s": float(np.degrees(np.linalg.norm(turn, axis=1) / size**2).max()),
        "reference_thrust": float(
            params["mass"] * size.max() / (rotors * params["k_eta"] * high**2)
        ),
    }


def path_figures(scenario: Scenario, t: np.ndarray, X: np.ndarray) -> dict[str, Any]:
    """The collision figures of paths ``X`` ``(T, n, d)`` (scenario units) sampled at times
    ``t``, by the simulation's own tests: a UAV collides with an obstacle when it enters the
    obstacle's reach (its clearance, centre to surface, at most its body's radius), or when
    the straight segment between two samples outside it passes through the obstacle
    ([`World.crossed`][swarmfield.model.geometry.World.crossed], exact; tested where the
    segment is long enough to reach one); two bodies collide when they begin to overlap
    ([`BodyContacts`][swarmfield.model.bodies.BodyContacts]). Moving obstacles are where they
    are at each sample.

    Returns
    -------
    dict
        ``collisions`` and ``min_clearance`` per UAV ``(n,)``, ``uav_collisions`` (pair
        entries), ``min_uav_distance`` and ``min_uav_gap``
        ([`uav_separation`][swarmfield.results.metrics.uav_separation]; ``None`` for one UAV),
        all in scenario units.
    """
    world = scenario.world
    frames, n, d = X.shape
    radius = scenario.radius
    if world.moving:
        clearance = np.stack([world.at(float(tk)).clearance(X[k]) for k, tk in enumerate(t)])
    else:
        clearance = world.clearance(X.reshape(-1, d)).reshape(frames, n)
    inside = clearance <= radius
    entries = inside[0].astype(int) + np.count_nonzero(inside[1:] & ~inside[:-1], axis=0)
    step = np.linalg.norm(np.diff(X, axis=0), axis=-1)
    k, i = np.nonzero((step >= clearance[:-1]) & ~inside[:-1] & ~inside[1:])
    if k.size and world.moving:
        hit = np.zeros(k.size, dtype=bool)
        for m in np.unique(k):
            here = k == m
            hit[here] = world.at(float(t[m + 1])).crossed(X[m, i[here]], X[m + 1, i[here]])
    elif k.size:
        hit = world.crossed(X[k, i], X[k + 1, i])
    if k.size:
        np.add.at(entries, i[hit], 1)
    bodies = BodyContacts(radius)
    pairs = sum(bodies.update(X[m])[0] for m in range(frames))
    distance, gap = uav_separation(X, radius)
    return {
        "collisions": entries,
        "min_clearance": clearance.min(axis=0),
        "uav_collisions": int(pairs),
        "min_uav_distance": distance,
        "min_uav_gap": gap,
    }


def _metres(value: float | None, scale: float) -> float | None:
    """A length in scenario units in metres; ``None`` for none (no obstacle, one UAV)."""
    return None if value is None or not np.isfinite(value) else float(value) * scale


def _in_metres(figures: dict[str, Any], scale: float) -> dict[str, Any]:
    """The run's totals of [`path_figures`][], lengths in metres."""
    return {
        "collisions": int(figures["collisions"].sum()),
        "uav_collisions": figures["uav_collisions"],
        "min_clearance": _metres(figures["min_clearance"].min(), scale),
        "min_uav_gap": _metres(figures["min_uav_gap"], scale),
        "min_uav_distance": _metres(figures["min_uav_distance"], scale),
    }


@dataclass
class Tracking:
    """A run's paths as a vehicle model flew them.

    Attributes
    ----------
    scenario
        The run's scenario.
    scale
        Metres per scenario unit.
    t
        ``(K,)`` sample times, seconds on the run's clock, from before its start
        ([`Reference`][]).
    position, velocity
        ``(K, n, 3)`` the flown states, metres and m/s (a 2D run's flight level at ``z = 0``).
    attitude
        ``(K, n, 4)`` the flown attitudes, unit quaternions ``(x, y, z, w)``.
    rotor_speeds
        ``(K, n, 4)`` rad/s.
    reference
        The [`Reference`][] flown.
    summary
        The contents of ``summary.json`` (see ``docs/flight.md``).
    """

    scenario: Scenario
    scale: float
    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    attitude: np.ndarray
    rotor_speeds: np.ndarray
    reference: Reference
    summary: dict[str, Any] = field(default_factory=dict)

    @property
    def X(self) -> np.ndarray:
        """``(K, n, d)`` the flown positions in scenario units and axes."""
        return self.position[..., : self.scenario.dim] / self.scale

    @property
    def error(self) -> np.ndarray:
        """``(K, n)`` distance of the flown from the planned positions, metres (horizontal
        in 2D)."""
        d = self.scenario.dim
        return np.linalg.norm(self.position[..., :d] - self.reference.planned[..., :d], axis=-1)

    @property
    def warning(self) -> str | None:
        """The one line naming the UAVs the vehicle could not follow, or ``None``."""
        return self.summary.get("warning")

    def write(self, folder: Path) -> None:
        """Write ``summary.json``, ``flown.npz`` and the figure ``track.png`` into ``folder``
        (a staging folder: see [`save`][])."""
        from swarmfield.plot import save_figure, tracking_figure

        ref = self.reference
        np.savez(
            folder / FLOWN_FILE,
            t=self.t,
            X=self.X,
            position=self.position,
            velocity=self.velocity,
            attitude=self.attitude,
            rotor_speeds=self.rotor_speeds,
            reference=ref.x,
            planned=ref.planned,
        )
        (folder / SUMMARY).write_text(strict_json(self.summary), encoding="utf-8")
        d = self.scenario.dim
        worst = max(u["rms_error"] for u in self.summary["uavs"])
        fig, _ = tracking_figure(
            self.scenario,
            self.t,
            ref.planned[..., :d] / self.scale,
            self.X,
            self.error,
            f"{self.scenario.name}: planned (solid) and flown (dashed) by the "
            f"{self.summary['vehicle']['model']} model; worst RMS error {worst:.3g} m",
        )
        save_figure(fig, folder / FIGURE)

    def save(self, out: str | Path, force: bool = False) -> Path:
        """Write the track folder ``out`` all or nothing
        ([`swarmfield.io.folders.staged`][]); an earlier one there is replaced only with
        ``force``."""
        marker = {"kind": "track", "model": self.summary["vehicle"]["model"], "scale": self.scale}
        with staged(out, force, marker) as stage:
            self.write(stage)
        return Path(out)


def track(
    result: Result,
    model: str = "quadrotor",
    scale: float = 1.0,
    jobs: int | None = None,
    rate: float = RATE,
    smoothing: float = SMOOTHING,
    drag_feedforward: bool = True,
    progress: Callable[[int], None] | None = None,
) -> Tracking:
    """Fly every UAV's recorded path on the vehicle ``model`` and measure the flown paths.

    Parameters
    ----------
    result
        The run.
    model
        A vehicle of `MODELS`.
    scale
        Metres per scenario unit of length.
    jobs
        Worker processes (default: one per core, at most one per UAV); 1 flies in this
        process.
    rate, smoothing, drag_feedforward
        See [`reference`][] and the module's "The reference".
    progress
        Called with the number of UAVs flown so far, after each.

    Returns
    -------
    Tracking
        The flown states and their summary.

    Warns
    -----
    TrackingWarning
        Once, naming the UAVs whose reference the vehicle could not follow.

    Raises
    ------
    OptionError
        An unknown model, or a scale, rate, smoothing or job count out of range.
    MissingExtraError
        rotorpy is not installed.
    """
    wall0 = time.perf_counter()
    vehicle = describe_vehicle(model)
    if jobs is not None and jobs < 1:
        raise OptionError(f"--jobs: must be at least 1, got {jobs}")
    ref = reference(result, scale, rate, smoothing)
    sc = result.scenario
    work = [
        _Job(model, ref.t, *(a[:, i] for a in (ref.x, ref.v, ref.a, ref.j, ref.s)),
             drag_feedforward=drag_feedforward)
        for i in range(sc.n)
    ]  # fmt: skip
    workers = min(sc.n, jobs or os.cpu_count() or 1)
    flights = []
    for flight in run_pool(_fly, work, workers):
        flights.append(flight)
        if progress is not None:
            progress(len(flights))
    states = {
        key: np.stack([f[key] for f in flights], axis=1)
        for key in ("position", "velocity", "attitude", "rotor_speeds")
    }
    tracking = Tracking(sc, scale, ref.t, reference=ref, **states)
    settings = {
        "rate_hz": rate,
        "smoothing_s": smoothing,
        "drag_feedforward": drag_feedforward,
        "jobs": workers,
    }
    tracking.summary = _summary(tracking, flights, vehicle, settings)
    tracking.summary["wall_time_s"] = time.perf_counter() - wall0
    if tracking.warning is not None:
        warnings.warn(tracking.warning, TrackingWarning, stacklevel=2)
    return tracking


def _limits(flight: dict[str, Any]) -> list[str]:
    """What the vehicle could not follow in one UAV's flight, in words."""
    out = []
    if flight["rotor_saturation"] > 0:
        out.append(f"rotors at their limits in {100 * flight['rotor_saturation']:.2g} % of steps")
    if flight["reference_tilt_deg"] > TILT_LIMIT:
        out.append(f"reference tilted {flight['reference_tilt_deg']:.3g} deg > {TILT_LIMIT:g}")
    if flight["reference_thrust"] > 1:
        out.append(f"reference thrust {flight['reference_thrust']:.3g} times the rotors'")
    if flight["lost_at"] is not None:
        out.append(f"control lost at t = {flight['lost_at']:.4g} s")
    return out


def _summary(
    tracking: Tracking,
    flights: list[dict[str, Any]],
    vehicle: dict[str, Any],
    settings: dict[str, Any],
) -> dict[str, Any]:
    """``summary.json``: the settings, the vehicle, each UAV's figures, the run's totals."""
    sc, scale, ref = tracking.scenario, tracking.scale, tracking.reference
    span = tracking.t >= 0
    error = tracking.error[span]
    altitude = np.abs(tracking.position[..., 2] - ref.planned[..., 2])[span]
    flown = path_figures(sc, tracking.t[span], tracking.X[span])
    planned = path_figures(sc, tracking.t[span], ref.planned[span][..., : sc.dim] / scale)
    q = tracking.attitude
    tilt = np.degrees(np.arccos(np.clip(1 - 2 * (q[..., 0] ** 2 + q[..., 1] ** 2), -1, 1)))
    uavs = []
    for i, flight in enumerate(flights):
        limits = _limits(flight)
        uavs.append(
            {
                "uav": i + 1,
                "rms_error": float(np.sqrt(np.mean(error[:, i] ** 2))),
                "max_error": float(error[:, i].max()),
                "max_altitude_error": float(altitude[:, i].max()),
                "collisions": int(flown["collisions"][i]),
                "min_clearance": _metres(flown["min_clearance"][i], scale),
                "max_tilt_deg": float(tilt[:, i].max()),
                "reference_tilt_deg": flight["reference_tilt_deg"],
                "reference_rate_deg_s": flight["reference_rate_deg_s"],
                "reference_thrust": flight["reference_thrust"],
                "rotor_saturation": flight["rotor_saturation"],
                "lost_at": flight["lost_at"],
                "followable": not limits,
                "limits": limits,
            }
        )
    failing = [u for u in uavs if u["limits"]]
    warning = None
    if failing:
        named = "; ".join(f"UAV {u['uav']}: {', '.join(u['limits'])}" for u in failing[:NAMED])
        more = f"; and {len(failing) - NAMED} more" if len(failing) > NAMED else ""
        warning = (
            f"the vehicle cannot follow the plan of {len(failing)} of {sc.n} UAVs ({named}{more})"
        )
    return {
        "scenario": sc.name,
        "dim": sc.dim,
        "n_uavs": sc.n,
        "scale": scale,
        **settings,
        "tilt_limit_deg": TILT_LIMIT,
        "t_start": float(tracking.t[0]),
        "t_end": float(tracking.t[-1]),
        "vehicle": vehicle,
        "followable": not failing,
        "worst_rms_error": max(u["rms_error"] for u in uavs),
        "worst_max_error": max(u["max_error"] for u in uavs),
        "flown": _in_metres(flown, scale),
        "planned": _in_metres(planned, scale),
        "uavs": uavs,
        "warning": warning,
    }
