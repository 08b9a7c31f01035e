"""The sections of a scenario file as pydantic models, with the caps every value is held to.

Every section is a [`Section`][]: frozen, strictly typed, finite, and closed to unknown keys
(rejected with a "did you mean" hint). The whole scenario and its cross-field checks are
[`swarmfield.model.scenario`][]; ``docs/scenario.md`` lists every key, generated from these
classes.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, ValidationError, model_validator

from swarmfield.errors import did_you_mean
from swarmfield.model import registry

#: Most UAVs in one scenario.
MAX_UAVS = 100_000
#: Most Euler steps in one run (``sim.t_max / sim.dt``).
MAX_STEPS = 2_000_000
#: Most UAV-steps in one run (steps times UAVs).
MAX_UAV_STEPS = 20_000_000
#: Most values one recorded time series may hold (frames x UAVs x axes; 80 MB of floats), and
#: the most the escape's stall window may hold.
MAX_RECORDED_VALUES = 10_000_000
#: The escape's stall window when ``planner.escape.window`` is not set: at least this many
#: seconds, this many time steps, and the time to fly this many ``stall_distance`` at ``v_max``
#: ([`EscapeSpec.stall_window`][]).
STALL_WINDOW, STALL_WINDOW_STEPS, STALL_WINDOW_DISTANCES = 0.01, 20, 10
#: Most UAV-edge pairs of polygons the fields evaluate each step (polygons are measured
#: densely; circles and boxes are culled, `swarmfield.model.geometry.MAX_CONTACTS`).
MAX_PAIRS = 2_000_000
#: Most steps of ``planner.escape.step`` one look-ahead or one traced escape arc may take.
MAX_ESCAPE_STEPS = 10_000

#: Largest magnitude of any other number in a scenario (gains, times, lengths, counts).
MAX_MAGNITUDE = 1e9
#: Largest magnitude of a coordinate: scenes up to 10,000 km in metres.
MAX_COORDINATE = 1e7

Positive = Annotated[float, Field(gt=0, le=MAX_MAGNITUDE)]
Magnitude = Annotated[float, Field(ge=-MAX_MAGNITUDE, le=MAX_MAGNITUDE)]
NonNegative = Annotated[float, Field(ge=0, le=MAX_MAGNITUDE)]
Count = Annotated[int, Field(ge=1, le=int(MAX_MAGNITUDE))]
Coordinate = Annotated[float, Field(ge=-MAX_COORDINATE, le=MAX_COORDINATE)]
Point = Annotated[list[Coordinate], Field(min_length=2, max_length=3)]


def _as_list(value: Any) -> Any:
    return [value] if isinstance(value, (int, float)) and not isinstance(value, bool) else value


#: One positive value per UAV, or one value for all (stored as a one-item list).
PerUAV = Annotated[list[Positive], BeforeValidator(_as_list), Field(min_length=1)]
#: The same, zero allowed.
PerUAVNonNegative = Annotated[list[NonNegative], BeforeValidator(_as_list), Field(min_length=1)]


class Section(BaseModel):
    """Base of every scenario section: frozen, strict types (no booleans or text where numbers
    belong, no numbers where text belongs), finite numbers only, unknown keys rejected."""

    model_config = ConfigDict(
        extra="forbid",
        frozen=True,
        allow_inf_nan=False,
        strict=True,
        use_attribute_docstrings=True,
    )

    @model_validator(mode="before")
    @classmethod
    def _reject_unknown_keys(cls, data: Any) -> Any:
        if isinstance(data, dict):
            known = list(cls.model_fields)
            for key in data:
                if key not in known:
                    raise ValueError(
                        f"unknown key {key!r}{did_you_mean(key, known)}; expected one of {known}"
                    )
        return data


class StallSpec(Section):
    """``sim.stall``: a run whose UAVs stop closing on the goal ends as ``stalled``, not as a
    ``timeout`` at `t_max`. A UAV makes progress when its distance beyond `tol` to its final
    slot (the goal less its offset) falls to `fraction` of what it was at its last progress
    (its mark), or below the mark by `share` of that distance at the start; the run stalls at
    the first step where every UAV not within `tol` has made none for `window`. ``null`` off;
    ``{}`` on with these defaults. Not in the paper."""

    window: Positive | None = None
    """[s] how long without progress makes a stall; ``null``: a quarter of `t_max`, and with
    `uavs.v_max` no less than the time to get under way (to fly twice `share` of the farthest
    UAV's distance to its slot at the lowest `v_max`, after reaching that speed at `a_max`)."""
    fraction: Annotated[float, Field(gt=0, lt=1)] = 0.9
    """[-] a UAV progresses when its distance beyond `tol` falls to this part of its mark (0.9:
    a tenth closer), the rule near the end ..."""
    share: Annotated[float, Field(gt=0, lt=1)] = 0.01
    """[-] ... or falls by this share of its distance beyond `tol` at the start, the rule far
    from the goal."""


class SimSettings(Section):
    """The ``sim`` section: integration and stopping."""

    dt: Positive = 5e-4
    """[s] Euler time step `dt` of the integration of eq. 1; at most `t_max`. Not in the paper,
    whose times are all multiples of 0.0005."""
    t_max: Positive = 3.0
    """[s] the run stops as ``timeout`` at this simulated time."""
    tol: Positive = 0.01
    """[m] the run stops as ``goal_reached`` at the first step where every UAV is closer than
    this to its target `X_gi`. Not in the paper (its final deviations are 0.008 to 0.010)."""
    collision: Literal["stop", "record"] = "stop"
    """[-] what a collision does (a body touching an obstacle, a step passing through one, two
    bodies overlapping): ``stop`` ends the run, ``record`` counts it and the run goes on."""
    max_step: Positive | None = None
    """[m] cap on each UAV's displacement in one step; ``null``: no cap. Not in the paper."""
    min_clearance: Positive | None = None
    """[m] clearance guard: each step is shortened along its path so the UAV comes no closer than
    this, beyond its body radius, to an obstacle; ``null`` (the default): no guard. A device of
    the simulator that no vehicle has (it moves a UAV where its planner did not send it): for
    a run safe by its own planning, use `planner.safety`. Not in the paper."""
    stall: StallSpec | None = Field(default_factory=StallSpec)
    """[-] the ``stalled`` stop ([`StallSpec`][swarmfield.model.sections.StallSpec]): on by
    default; ``null`` runs on to `t_max` however little the UAVs progress."""
    record_every: Count = 1
    """[-] keep every k-th step (and the last) in the result; path lengths and clearances are
    still accumulated over every step."""
    engine: Literal["auto", "numpy", "compiled"] = "auto"
    """[-] the loop that runs: ``numpy`` (the specification), ``compiled`` (numba; refused for a
    scenario it does not cover) or ``auto`` (compiled where it covers the scenario and numba is
    installed, else numpy)."""


class UAVs(Section):
    """The ``uavs`` section."""

    start: Annotated[list[Point], Field(min_length=1, max_length=MAX_UAVS)]
    """[m] start positions `X_i(0)`, one point per UAV, UAV 1 the leader; all 2D or all 3D."""
    gamma: PerUAV = [1.0]
    """[-] controller gain `gamma_i` of eq. 19 (no unit in the paper), one per UAV."""
    radius: PerUAVNonNegative = [0.0]
    """[m] body radius of each UAV; 0 is the paper's point. A body touching an obstacle, or two
    bodies overlapping, is a collision. Not in the paper."""
    v_max: PerUAV | None = None
    """[m/s] speed limit: the velocity flown is shortened to this norm; ``null``: none. Required
    by the ``orca`` planner. Not in the paper."""
    a_max: PerUAV | None = None
    """[m/s^2] acceleration limit: the velocity follows the command at most this fast, starting
    at rest; ``null``: the velocity is the command (eq. 1). Not in the paper."""


class FormationSpec(Section):
    """The ``formation`` section."""

    goal: Point
    """[m] the leader's fixed target `X_g1` (eq. 2)."""
    offsets: list[Point] | None = None
    """[m] formation offsets `D_i` of eq. 2, one per UAV, the leader's first and zero; follower i
    aims at `X_1 - D_i`. ``null``: all zero."""
    edges: list[Annotated[list[int], Field(min_length=2, max_length=2)]] = []
    """[-] undirected communication links as pairs of 1-based UAV numbers, the `a_ij = 1` of eq.
    3 (the consensus term of eq. 13); the graph must be connected, so more than one UAV needs
    links."""
    comm_range: Positive | None = None
    """[m] the distance over which a link works, used only by the results' connectivity metric
    (the fraction of frames with every link within it); ``null``: no metric. Not in the paper."""


class CircleSpec(Section):
    """A circle (2D) or sphere (3D)."""

    center: Point
    """[m] the centre `X_obs` of the circle (2D) or sphere (3D)."""
    radius: Positive
    """[m] its radius (the paper's 0.5)."""


class BoxSpec(Section):
    """An axis-aligned rectangle (2D) or box (3D) between two opposite corners."""

    min: Point
    """[m] the corner with the smallest coordinate on every axis."""
    max: Point
    """[m] the opposite corner; it must exceed `min` on every axis."""


class PolygonSpec(Section):
    """A simple polygon, 2D only."""

    vertices: Annotated[list[Point], Field(min_length=3)]
    """[m] the corners in order (either orientation), the first not repeated at the end; a simple
    polygon with no repeated corner and no corner on the straight line through its neighbours."""


#: Most waypoints of one moving obstacle.
MAX_WAYPOINTS = 10_000


class MotionSpec(Section):
    """``obstacles[k].motion``: a constant ``velocity`` or time-stamped ``waypoints``
    ``[t, x, y(, z)]`` of the obstacle's reference point (see [`swarmfield.model.motion`][])."""

    velocity: Annotated[list[Magnitude], Field(min_length=2, max_length=3)] | None = None
    """[m/s] constant velocity of the obstacle, from where it is drawn at `t = 0`; give this or
    `waypoints`."""
    waypoints: (
        Annotated[
            list[Annotated[list[Coordinate], Field(min_length=3, max_length=4)]],
            Field(min_length=1, max_length=MAX_WAYPOINTS),
        ]
        | None
    ) = None
    """[s, m] time-stamped positions ``[t, x, y(, z)]`` of the obstacle's reference point (a
    circle's or box's centre, the mean of a polygon's vertices), linear in between, holding the
    first before its time and the last after it; times from 0 up, increasing. The drawn
    coordinates then give only the shape."""

    @model_validator(mode="after")
    def _one_kind(self) -> MotionSpec:
        if (self.velocity is None) == (self.waypoints is None):
            raise ValueError("give exactly one of velocity or waypoints")
        return self


class ObstacleSpec(Section):
    """One entry of ``obstacles``: exactly one shape key, and optionally its ``motion``."""

    circle: CircleSpec | None = None
    """[-] a circle (2D) or sphere (3D) obstacle, `center` and `radius`; each entry holds exactly
    one shape."""
    sphere: CircleSpec | None = None
    """[-] the same shape as `circle`, under the name 3D files read better with."""
    box: BoxSpec | None = None
    """[-] an axis-aligned rectangle (2D) or box (3D) obstacle between the corners `min` and
    `max`."""
    polygon: PolygonSpec | None = None
    """[-] a polygon obstacle given by its `vertices`, 2D only."""
    motion: MotionSpec | None = None
    """[-] how the obstacle moves (it translates, never turns); ``null``: it stays where it is
    drawn. Not in the paper."""

    @model_validator(mode="after")
    def _one_shape(self) -> ObstacleSpec:
        given = [k for k in SHAPE_KEYS if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(
                f"give exactly one shape ({', '.join(SHAPE_KEYS)}), got {given or 'none'}"
            )
        return self

    @property
    def shape(self) -> CircleSpec | BoxSpec | PolygonSpec:
        """The one shape this entry holds."""
        return next(getattr(self, k) for k in SHAPE_KEYS if getattr(self, k) is not None)


SHAPE_KEYS = ("circle", "sphere", "box", "polygon")


class ControllerSpec(Section):
    """``planner.controller``: one of the Table 1 pairs and how eq. 19 applies it."""

    s: Literal["sign", "sat", "smooth"] = "sat"
    """[-] direction function `s` of Table 1 in eq. 19: ``sign``, ``sat`` (the saturation
    `5(abs(z + 0.1) - abs(z - 0.1))`) or ``smooth`` (`z / (abs(z) + 0.1)`)."""
    phi: Literal["linear", "finite-time", "fixed-time"] = "fixed-time"
    """[-] shaping function `phi` of Table 1 in eq. 19: ``linear`` (`z`, exponential
    convergence), ``finite-time`` (`2 z^0.5`) or ``fixed-time`` (`2 z^0.5 + 2 z^1.5`)."""
    mode: Literal["componentwise", "direction", "cruise"] = "componentwise"
    """[-] how eq. 19 applies `s` and `phi`: ``componentwise`` to each component of the smoothed
    force `F'` (as printed) or ``direction`` to its norm, keeping the direction of `F'` (not in
    the paper); ``cruise`` keeps the direction of `F'` and sets the speed from the distance
    `rho` to the UAV's target, `min(v_max, rho / approach, sqrt(2 brake a_max rho))` (`s`,
    `phi` and the gains `gamma` unused; needs `uavs.v_max`; not in the paper)."""
    approach: Positive = 0.25
    """[s] ``cruise``: near its target a UAV closes on it at its distance over this time."""
    brake: Annotated[float, Field(gt=0, le=1)] = 0.5
    """[-] ``cruise`` with `uavs.a_max`: the speed is at most what stops the UAV at its target
    decelerating at this fraction of `a_max`."""


#: An angle in degrees, 0 to 180.
Degrees = Annotated[float, Field(ge=0, le=180)]
#: Turns from ``F_rep`` an escape may start at (``planner.escape.start_turns``).
StartTurns = Annotated[list[Degrees], Field(min_length=1, max_length=8)]


class EscapeSpec(Section):
    """``planner.escape``: local-minimum detection and annealing (see
    [`swarmfield.method.escape`][]).

    Angles are in degrees. Used by ``sa-apf`` and ``dsa-aapf``.
    """

    detection: Literal["stall", "lookahead"] = "lookahead"
    """[-] how a trap is found: ``stall``, a UAV inside an influence zone, farther than
    `goal_margin` from its target, that moved less than `stall_distance` over the stall window;
    ``lookahead`` adds, for the leader, its own field followed ahead of it (an escape starts
    where that path stalls). Not in the paper."""
    lookahead: Positive = 15.0
    """[m] how far ahead, in steps of `step`, the leader's own field is followed with
    ``detection: lookahead``. Not in the paper."""
    window: Positive | None = None
    """[s] the stall window: a UAV that moves less than `stall_distance` over it is stalled; also
    how often the look-ahead and the trail are updated. ``null``: the largest of 0.01 s, 20 time
    steps and the time to fly 10 `stall_distance` at the lowest `uavs.v_max`. Not in the paper."""
    stall_distance: Positive = 0.1
    """[m] the least net movement over the stall window that is not a stall; an escaping UAV that
    moves less gives up. Not in the paper."""
    goal_margin: NonNegative = 0.5
    """[m] a UAV this close to its target is never taken as trapped. Not in the paper."""
    t0: Positive = 10.0
    """[-] initial temperature `T_0` of the annealing (eqs. 20-21), in units of the energy; the
    paper's 10."""
    beta: Annotated[float, Field(gt=0, lt=1)] = 0.99
    """[-] cooling factor `beta` of eq. 21, `T <- beta T` once per annealing iteration; the
    paper's 0.99."""
    t_min: Positive = 1e-3
    """[-] an escape gives up when the temperature falls below this. Not in the paper."""
    max_iterations: Count = 2000
    """[-] most annealing iterations of one escape before it gives up. Not in the paper."""
    max_attempts: Count = 20
    """[-] most escapes one UAV may start in a run. Not in the paper."""
    step: Positive = 0.3
    """[m] path flown per annealing iteration (``step_mode: distance``) and length of each
    candidate segment checked for `clearance`; also the step of the look-ahead and of traced
    arcs, and the spacing of the leader's trail. Not in the paper."""
    step_mode: Literal["distance", "controller"] = "distance"
    """[-] when an annealing iteration is made: ``distance``, every `step` of path flown;
    ``controller``, every Euler step, as printed."""
    max_length: Positive = 30.0
    """[m] an escape gives up after flying this far, and a traced arc ends there. Not in the
    paper."""
    stop_turning: bool = False
    """[-] ``true``: `F_e` turns no further than the direction of `F_att(t_s)`; ``false``: it
    turns on, as printed."""
    clearance: Positive = 0.1
    """[m] room, beyond the largest body radius, that a candidate escape segment, the way to the
    target (``escape_test: sight``) and a follower's way to its slot or a trail point must keep
    from every obstacle. Not in the paper."""
    min_distance: NonNegative = 0.0
    """[m] the escape test counts only once the UAV is this far from the trap. Not in the paper."""
    c: Annotated[float, Field(gt=1, le=MAX_MAGNITUDE)] = 1.28
    """[-] rotation constant `c` of section 3.3: each turn is drawn from `(0, theta_c - pi/c]`,
    and the deflected escape starts only where `theta_c > pi/c`; the paper's 1.28."""
    theta0: Annotated[float, Field(gt=0, le=180)] = 80.0
    """[deg] escape angle threshold `theta_0` of section 3.3: with ``escape_test: angle`` the
    escape ends once the angle between `X - X_trap` and `F_e(t_s)` reaches it (the paper's 4 pi /
    9 = 80 deg)."""
    max_rotation: Annotated[float, Field(gt=0, le=180)] | None = 10.0
    """[deg] cap on the turn of one annealing iteration, also the turn used where `(0, theta_c -
    pi/c]` is empty; ``null``: the paper's interval uncapped (10 deg where it is empty). Not in
    the paper."""
    direction_rule: Literal["trace", "cross", "angles"] = "trace"
    """[-] the sense `F_e` turns in: ``trace`` traces both senses (from every start turn) and
    flies the shorter way out; ``cross`` turns clockwise when `cross(F_att, F_att - F_rep) < 0`;
    ``angles`` is the paper's polar-angle rule of eq. 22, wrong across +-180 deg."""
    start_turns: StartTurns = [0.0, 45.0, 90.0]
    """[deg] with ``direction_rule: trace``, the turns from `F_rep(t_s)` toward `F_att` that
    `F_e` may start at, each traced, the shortest way out flown; ``[0]`` is the paper's reading,
    `F_e` starting as `F_rep(t_s)` itself."""
    energy: Literal["total", "repulsive"] = "repulsive"
    """[-] energy `E` of the Metropolis rule (eq. 20) of the deflected escape: ``total``, the
    potential `U` of eqs. 11-12 (as printed), or ``repulsive``, eq. 12's part only; ``sa-apf``
    always uses ``total``."""
    slide: bool = True
    """[-] ``true``: an escape heading into a wall is turned along it. Not in the paper."""
    with_repulsion: bool = False
    """[-] ``true``: an escaping UAV flies `F_e` plus the local repulsion, not `F_e` alone. Not
    in the paper."""
    escape_test: Literal["sight", "angle"] = "sight"
    """[-] when an escape has succeeded, once `min_distance` from the trap: ``sight``, the
    straight way to the target is clear; ``angle``, the paper's test `theta_d >= theta0`
    (``sa-apf``: the distance alone)."""
    suspend_links: Literal["escaping", "blocked", "never"] = "escaping"
    """[-] which links of eq. 13's consensus term are cut: ``escaping``, every link of a UAV that
    escapes or follows the trail; ``blocked``, every link whose straight line runs through an
    obstacle; ``never``. Not in the paper."""
    follow: Literal["slot", "trail"] = "trail"
    """[-] a follower's target: ``slot``, always `X_1 - D_i` (eq. 2); ``trail``, the newest point
    of the leader's trail it can see while the way to its slot is blocked. Not in the paper."""

    def stall_window(self, dt: float, v_max: np.ndarray | None) -> float:
        """The stall test's window in seconds: ``window`` when set, else the largest of
        `STALL_WINDOW` (the paper's scale), `STALL_WINDOW_STEPS` steps of ``dt``
        (enough to average chatter) and, with speed limits, the time to fly
        `STALL_WINDOW_DISTANCES` ``stall_distance`` at the lowest ``v_max`` (so a UAV
        flying steadily at a tenth of its top speed is never taken as stalled)."""
        if self.window is not None:
            return self.window
        window = max(STALL_WINDOW, STALL_WINDOW_STEPS * dt)
        if v_max is not None:
            window = max(window, STALL_WINDOW_DISTANCES * self.stall_distance / float(v_max.min()))
        return window

    def stall_steps(self, dt: float, v_max: np.ndarray | None) -> int:
        """[`stall_window`][] in steps of ``dt``, rounded (both engines size the detector
        and time the look-ahead by it)."""
        return round(self.stall_window(dt, v_max) / dt)

    @model_validator(mode="after")
    def _bounded_arcs(self) -> EscapeSpec:
        for name in ("lookahead", "max_length"):
            steps = getattr(self, name) / self.step
            if steps > MAX_ESCAPE_STEPS:
                raise ValueError(
                    f"{name} / step = {steps:.3g} steps, over the limit of "
                    f"{MAX_ESCAPE_STEPS:,}; raise step or lower {name}"
                )
        return self


class SeparationSpec(Section):
    """``planner.separation``: repulsion between UAV bodies,
    [`swarmfield.method.fields.separation`][]."""

    radius: Positive
    """[m] the gap `R` (centre distance less both body radii) below which two UAVs repel."""
    gain: Positive
    """[-] gain `K` of the repulsion `K/2 (1/s - 1/R)^2` between two UAVs at gap `s` (eq. 6's
    form with the gap for the obstacle distance)."""


class OrcaSpec(Section):
    """``planner.orca``: settings of the ORCA peer ([`swarmfield.method.orca`][]), in seconds and
    scene units; ``neighbor_dist`` defaults to ``v_max * time_horizon`` plus two body radii."""

    time_horizon: Positive = 2.0
    """[s] RVO2's time horizon: the velocity chosen avoids the other agents for this long."""
    obstacle_time_horizon: Positive = 1.0
    """[s] RVO2's time horizon for the obstacles."""
    neighbor_dist: Positive | None = None
    """[m] how far RVO2 looks for other agents; ``null``: the largest `uavs.v_max` times
    `time_horizon`, plus twice the largest body radius."""
    max_neighbors: Annotated[int, Field(ge=1, le=1000)] = 10
    """[-] most other agents RVO2 takes into account per UAV."""
    approach_time: Positive = 0.25
    """[s] the preferred velocity points to the UAV's target `X_gi` (eq. 2) at its distance over
    this time, capped by `uavs.v_max`."""


class SafetySpec(Section):
    """``planner.safety``: the safety filter under every planner
    ([`swarmfield.method.safety`][]): each step, the velocity nearest the planner's that keeps
    every body `margin` clear of every obstacle and every other body (control barrier
    functions). ``{}`` turns it on with these defaults. Not in the paper."""

    gamma: Positive = 5.0
    """[1/s] barrier rate `gamma`: a body may close its gap `h` at most at `gamma h`, so it slows
    down from a gap of its speed over `gamma`; `gamma * sim.dt` must be at most 1."""
    margin: NonNegative = 0.05
    """[m] the gap kept between body surfaces, and between a body and an obstacle."""
    brake: Annotated[float, Field(gt=0, le=1)] = 0.5
    """[-] with `uavs.a_max`, the fraction of it the braking margin plans with: a body
    approaches no faster than it can stop within the gap at `brake * a_max`."""
    reach: Positive | None = None
    """[m] the barriers a UAV takes into account lie within this distance; ``null``: as far as
    a barrier can bind, for an obstacle the gap a body closes on it (at its speed bound,
    `uavs.v_max`, else twice its commanded speed, plus the fastest obstacle's) over `1 / gamma`
    or, with `uavs.a_max`, over its braking distance, plus the margin and a body radius; for
    another body the same at twice the bound, plus two body radii."""
    max_barriers: Annotated[int, Field(ge=1, le=64)] = 12
    """[-] most barriers (the nearest) one UAV's programme holds."""


class GuidanceSpec(Section):
    """``planner.guidance``: the leader follows the shortest route to the goal as a moving
    sub-goal, and the followers file into a column where the formation does not fit
    ([`swarmfield.method.guidance`][]). ``{}`` turns it on with these defaults. Not in the
    paper."""

    margin: NonNegative | None = None
    """[m] the route keeps this far from the obstacles, beyond the largest body radius;
    ``null``: 0.1 with ``planner.safety`` on, ``rho0 / 3`` without it (the repulsion then
    stays in the field and would push the UAVs off a route that grazes the obstacles)."""
    lookahead: Positive = 2.0
    """[m] the leader's target is the route point this far along the route beyond its own
    progress on it."""
    detour: Annotated[float, Field(ge=1)] = 1.25
    """[-] the route on which the whole formation fits (obstacles grown by its radius as
    well) is flown when it is at most this many times as long as the shortest; else the
    shortest, with the followers in a column where the formation does not fit."""
    spacing: Positive | None = None
    """[m] distance along the route between UAVs in the column; ``null``: twice the largest body
    radius plus the larger of twice the route's margin and the separation radius."""
    window: Positive = 2.0
    """[s] the route is planned again when the leader has not progressed `progress` along it
    for this long."""
    progress: Positive = 0.5
    """[m] the progress along the route that resets the window."""


class PlannerSpec(Section):
    """The ``planner`` section; defaults are the paper's section 4.2 values where it gives them."""

    name: str = "aapf"
    """[-] the planner: ``apf`` (classical APF, eqs. 4-10), ``aapf`` (adaptive APF, section 3.2),
    ``sa-apf`` (``apf`` with plain annealing), ``dsa-aapf`` (the paper's method) or ``orca`` (the
    RVO2 peer); each reads the keys its docstring names."""
    k_att0: Positive = 3.0
    """[-] attractive gain `k_att0`: the constant gain of ``apf`` and ``sa-apf`` (eqs. 5 and 8),
    the baseline of eq. 18's adaptive gain and, with ``adaptive_gain: goal``, the gain of eq.
    13's consensus term."""
    k_rep: NonNegative = 3.0
    """[-] repulsive gain `k_rep` of eqs. 6, 9, 12 and 14-16; 0 turns the repulsion off."""
    rho0: Positive = 3.0
    """[m] obstacle influence radius `rho_0` (eqs. 6, 9, 12 and 14): no repulsion beyond it;
    closer, a UAV is in an influence zone (eq. 18's gain, trap detection; for ``orca`` the zone
    flag only)."""
    alpha: Annotated[float, Field(ge=0, lt=1)] = 0.2
    """[-] smoothing coefficient `alpha` of eq. 17, `F' = alpha F'_prev + (1 - alpha) F`; 0 is no
    smoothing (``aapf``, ``dsa-aapf``)."""
    b: Positive = 0.9
    """[-] exponent `b` of the goal distance `rho_g` in the repulsion, eqs. 12, 15 and 16."""
    rho_g: Positive = 0.2
    """[m] goal proximity threshold `rho_g` of eq. 18: within it, outside every influence zone,
    the gain is `h_i k_att0`."""
    h: PerUAV = [1.0]
    """[-] gain factor `h_i` of eq. 18 (the text's `lambda`): `k = h_i k_att0` within `rho_g` of
    the target, outside every influence zone; one per UAV."""
    tau: PerUAV = [1.0]
    """[m] factor `tau_i` of eq. 18: `k = tau_i k_att0 / (rho_g + delta)` beyond `rho_g`, outside
    every influence zone (a length, as it is divided by the goal distance); one per UAV."""
    adaptive_gain: Literal["goal", "both"] = "goal"
    """[-] where eq. 18's gain `k_i` acts in eq. 13: ``goal``, on the goal term only, the
    consensus term at `k_att0`; ``both``, on both terms, as printed."""
    polygon_field: Literal["edges", "nearest"] = "edges"
    """[-] a polygon's repulsion: ``edges``, summed over its edges, smooth in inside corners (not
    in the paper); ``nearest``, eq. 9 literally, at the nearest boundary point."""
    controller: ControllerSpec = Field(default_factory=ControllerSpec)
    """[-] the Table 1 controller and how eq. 19 applies it."""
    escape: EscapeSpec = Field(default_factory=EscapeSpec)
    """[-] trap detection and the annealing escape of section 3.3 (``sa-apf`` and ``dsa-aapf``)."""
    separation: SeparationSpec | None = None
    """[-] repulsion between UAV bodies, added to the field planners' resultant before eq. 17;
    ``null``: none. Not in the paper."""
    orca: OrcaSpec = Field(default_factory=OrcaSpec)
    """[-] settings of the ``orca`` peer. Not in the paper."""
    safety: SafetySpec | None = None
    """[-] the safety filter under the planner's velocities; ``null``: off, ``{}``: on with its
    defaults. Not in the paper."""
    guidance: GuidanceSpec | None = None
    """[-] the route the leader follows and the column through gaps; ``null``: off, ``{}``: on
    with its defaults. Not in the paper."""

    @model_validator(mode="after")
    def _known_planner(self) -> PlannerSpec:
        known = registry.planner_names()
        if self.name not in known:
            hint = did_you_mean(self.name, known)
            raise ValueError(f"unknown planner {self.name!r}{hint}; expected one of {known}")
        return self


def _format_location(loc: tuple[int | str, ...]) -> str:
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def _short_repr(value: Any, width: int = 40) -> str:
    text = repr(value)
    return text if len(text) <= width else text[: width - 3] + "..."


def validation_message(err: ValidationError, root: str = "scenario") -> str:
    """One line naming the first invalid field of ``err`` and the problem (and how many more);
    a problem of the whole mapping (an unknown key) is named after ``root``."""
    first = err.errors()[0]
    loc = first["loc"]
    msg = first["msg"].removeprefix("Value error, ")
    if first["type"].endswith(("_type", "_parsing")) and "input" in first:
        msg += f" (got {_short_repr(first['input'])})"
    where = _format_location(loc) or root
    more = len(err.errors()) - 1
    return f"{where}: {msg}" + (f" (and {more} more problem{'s' * (more > 1)})" if more else "")
