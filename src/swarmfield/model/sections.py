"""The sections of a scenario file as pydantic models, with the caps every value is held to.

Every section is a :class:`Section`: frozen, strictly typed, finite, and closed to unknown keys
(rejected with a "did you mean" hint). The whole scenario and its cross-field checks are
:mod:`swarmfield.model.scenario`; ``docs/scenario.md`` lists every key, generated from these
classes.
"""

from __future__ import annotations

import difflib
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, ValidationError, model_validator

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
#: (:meth:`EscapeSpec.stall_window`).
STALL_WINDOW, STALL_WINDOW_STEPS, STALL_WINDOW_DISTANCES = 0.01, 20, 10
#: Most UAV-edge pairs of polygons the fields evaluate each step (polygons are measured
#: densely; circles and boxes are culled, :data:`swarmfield.model.geometry.MAX_CONTACTS`).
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

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False, strict=True)

    @model_validator(mode="before")
    @classmethod
    def _reject_unknown_keys(cls, data: Any) -> Any:
        if isinstance(data, dict):
            known = list(cls.model_fields)
            for key in data:
                if key not in known:
                    close = difflib.get_close_matches(str(key), known, n=1)
                    hint = f" (did you mean {close[0]!r}?)" if close else ""
                    raise ValueError(f"unknown key {key!r}{hint}; expected one of {known}")
        return data


class SimSettings(Section):
    """The ``sim`` section: integration and stopping."""

    dt: Positive = 5e-4
    t_max: Positive = 3.0
    tol: Positive = 0.01
    collision: Literal["stop", "record"] = "stop"
    max_step: Positive | None = None
    min_clearance: Positive | None = None
    record_every: Count = 1
    engine: Literal["auto", "numpy", "compiled"] = "auto"


class UAVs(Section):
    """The ``uavs`` section."""

    start: Annotated[list[Point], Field(min_length=1, max_length=MAX_UAVS)]
    gamma: PerUAV = [1.0]
    radius: PerUAVNonNegative = [0.0]
    v_max: PerUAV | None = None
    a_max: PerUAV | None = None


class FormationSpec(Section):
    """The ``formation`` section."""

    goal: Point
    offsets: list[Point] | None = None
    edges: list[Annotated[list[int], Field(min_length=2, max_length=2)]] = []
    comm_range: Positive | None = None


class CircleSpec(Section):
    """A circle (2D) or sphere (3D)."""

    center: Point
    radius: Positive


class BoxSpec(Section):
    """An axis-aligned rectangle (2D) or box (3D) between two opposite corners."""

    min: Point
    max: Point


class PolygonSpec(Section):
    """A simple polygon, 2D only."""

    vertices: Annotated[list[Point], Field(min_length=3)]


#: Most waypoints of one moving obstacle.
MAX_WAYPOINTS = 10_000


class MotionSpec(Section):
    """``obstacles[k].motion``: a constant ``velocity`` or time-stamped ``waypoints``
    ``[t, x, y(, z)]`` of the obstacle's reference point (see :mod:`swarmfield.model.motion`)."""

    velocity: Annotated[list[Magnitude], Field(min_length=2, max_length=3)] | None = None
    waypoints: (
        Annotated[
            list[Annotated[list[Coordinate], Field(min_length=3, max_length=4)]],
            Field(min_length=1, max_length=MAX_WAYPOINTS),
        ]
        | None
    ) = None

    @model_validator(mode="after")
    def _one_kind(self) -> MotionSpec:
        if (self.velocity is None) == (self.waypoints is None):
            raise ValueError("give exactly one of velocity or waypoints")
        return self


class ObstacleSpec(Section):
    """One entry of ``obstacles``: exactly one shape key, and optionally its ``motion``."""

    circle: CircleSpec | None = None
    sphere: CircleSpec | None = None
    box: BoxSpec | None = None
    polygon: PolygonSpec | None = None
    motion: MotionSpec | None = None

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
    phi: Literal["linear", "finite-time", "fixed-time"] = "fixed-time"
    mode: Literal["componentwise", "direction"] = "componentwise"


#: An angle in degrees, 0 to 180.
Degrees = Annotated[float, Field(ge=0, le=180)]
#: Turns from ``F_rep`` an escape may start at (``planner.escape.start_turns``).
StartTurns = Annotated[list[Degrees], Field(min_length=1, max_length=8)]


class EscapeSpec(Section):
    """``planner.escape``: local-minimum detection and annealing (see :mod:`swarmfield.method.escape`).

    Angles are in degrees. Used by ``sa-apf`` and ``dsa-aapf``.
    """

    detection: Literal["stall", "lookahead"] = "lookahead"
    lookahead: Positive = 15.0
    window: Positive | None = None
    stall_distance: Positive = 0.1
    goal_margin: NonNegative = 0.5
    t0: Positive = 10.0
    beta: Annotated[float, Field(gt=0, lt=1)] = 0.99
    t_min: Positive = 1e-3
    max_iterations: Count = 2000
    max_attempts: Count = 20
    step: Positive = 0.3
    step_mode: Literal["distance", "controller"] = "distance"
    max_length: Positive = 30.0
    stop_turning: bool = False
    clearance: Positive = 0.1
    min_distance: NonNegative = 0.0
    c: Annotated[float, Field(gt=1, le=MAX_MAGNITUDE)] = 1.28
    theta0: Annotated[float, Field(gt=0, le=180)] = 80.0
    max_rotation: Annotated[float, Field(gt=0, le=180)] | None = 10.0
    direction_rule: Literal["trace", "cross", "angles"] = "trace"
    start_turns: StartTurns = [0.0, 45.0, 90.0]
    energy: Literal["total", "repulsive"] = "repulsive"
    slide: bool = True
    with_repulsion: bool = False
    escape_test: Literal["sight", "angle"] = "sight"
    suspend_links: Literal["escaping", "blocked", "never"] = "escaping"
    follow: Literal["slot", "trail"] = "trail"

    def stall_window(self, dt: float, v_max: np.ndarray | None) -> float:
        """The stall test's window in seconds: ``window`` when set, else the largest of
        :data:`STALL_WINDOW` (the paper's scale), :data:`STALL_WINDOW_STEPS` steps of ``dt``
        (enough to average chatter) and, with speed limits, the time to fly
        :data:`STALL_WINDOW_DISTANCES` ``stall_distance`` at the lowest ``v_max`` (so a UAV
        flying steadily at a tenth of its top speed is never taken as stalled)."""
        if self.window is not None:
            return self.window
        window = max(STALL_WINDOW, STALL_WINDOW_STEPS * dt)
        if v_max is not None:
            window = max(window, STALL_WINDOW_DISTANCES * self.stall_distance / float(v_max.min()))
        return window

    def stall_steps(self, dt: float, v_max: np.ndarray | None) -> int:
        """:meth:`stall_window` in steps of ``dt``, rounded (both engines size the detector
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
    """``planner.separation``: repulsion between UAV bodies, :mod:`swarmfield.method.fields.separation`."""

    radius: Positive
    gain: Positive


class OrcaSpec(Section):
    """``planner.orca``: settings of the ORCA peer (:mod:`swarmfield.method.orca`), in seconds and
    scene units; ``neighbor_dist`` defaults to ``v_max * time_horizon`` plus two body radii."""

    time_horizon: Positive = 2.0
    obstacle_time_horizon: Positive = 1.0
    neighbor_dist: Positive | None = None
    max_neighbors: Annotated[int, Field(ge=1, le=1000)] = 10
    approach_time: Positive = 0.25


class PlannerSpec(Section):
    """The ``planner`` section; defaults are the paper's section 4.2 values where it gives them."""

    name: str = "aapf"
    k_att0: Positive = 3.0
    k_rep: NonNegative = 3.0
    rho0: Positive = 3.0
    alpha: Annotated[float, Field(ge=0, lt=1)] = 0.2
    b: Positive = 0.9
    rho_g: Positive = 0.2
    h: PerUAV = [1.0]
    tau: PerUAV = [1.0]
    adaptive_gain: Literal["goal", "both"] = "goal"
    polygon_field: Literal["edges", "nearest"] = "edges"
    controller: ControllerSpec = Field(default_factory=ControllerSpec)
    escape: EscapeSpec = Field(default_factory=EscapeSpec)
    separation: SeparationSpec | None = None
    orca: OrcaSpec = Field(default_factory=OrcaSpec)

    @model_validator(mode="after")
    def _known_planner(self) -> PlannerSpec:
        known = registry.planner_names()
        if self.name not in known:
            close = difflib.get_close_matches(self.name, known, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ValueError(
                f"unknown planner {self.name!r}{hint}; expected one of {known}"
            )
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


