"""Missions for flight stacks: a run's paths as per-UAV waypoint lists in geodetic coordinates.

Each UAV's recorded path is thinned, by Ramer-Douglas-Peucker ([`simplify`][]: every dropped
point lies within ``tolerance`` of the kept polyline) or at equal ``spacing`` along the path
([`resample`][]), then placed on the Earth: the scenario's axes are local East, North, Up
metres (``scale`` metres per scenario unit) about ``origin`` (latitude, longitude in degrees,
altitude in metres above the WGS84 ellipsoid, as GNSS reports it), converted with pymap3d.
A 2D run is flown at ``altitude`` metres above the origin.

Three formats, one mission per UAV (a ground station flies one vehicle per plan):

``csv``
    ``waypoints.csv``: every UAV's waypoints with time, local ENU and geodetic coordinates.
``qgc-wpl``
    ``uav-<i>.waypoints``: the plain-text ``QGC WPL 110`` format (mavlink.io/en/file_formats):
    the home (the UAV's start on the ground), a take-off above it, then the waypoints,
    altitudes relative to home (``MAV_FRAME_GLOBAL_RELATIVE_ALT``), each leg's speed set by a
    ``MAV_CMD_DO_CHANGE_SPEED`` before the waypoint it flies to.
``qgc-plan``
    ``uav-<i>.plan``: QGroundControl's JSON plan (docs.qgroundcontrol.com, "Plan File
    Format") with the same items.

Timing. Leg ``i`` runs from waypoint ``i - 1`` to waypoint ``i``; its planned speed is its
horizontal length over its duration (the recorded times of its ends), so a vehicle holding it
reaches every waypoint when the run did. ``DO_CHANGE_SPEED`` (ground speed, throttle
unchanged) is written before the first leg and before every leg whose speed, rounded to
0.01 m/s and at least `SPEED_MIN`, differs from the last one written by more than
``speed_step`` (0.1 m/s by default). A flight stack applies it from the preceding waypoint
on, i.e. to that leg: ArduPilot's ``AP_Mission`` starts the DO commands that follow a NAV
command when that command completes, with the next NAV command; PX4 runs the items in order
too. Climb and descent rates are not set: they are the
vehicle's (ArduCopter ``WPNAV_SPEED_UP``/``WPNAV_SPEED_DN``). A leg faster than a multirotor's
documented range (`SPEED_MAX`, `CLIMB_MAX`, `DESCENT_MAX`) is reported by a
[`SpeedWarning`][swarmfield.errors.SpeedWarning].

Needs the ``missions`` extra (pymap3d).
"""

from __future__ import annotations

import csv
import io
import json
import math
import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from swarmfield.errors import OptionError, SpeedWarning, missing_extra

if TYPE_CHECKING:
    from swarmfield.results.result import Result

FORMATS = ("csv", "qgc-plan", "qgc-wpl")
#: MAVLink commands and frames used (common.xml).
NAV_WAYPOINT, NAV_TAKEOFF, DO_CHANGE_SPEED = 16, 22, 178
FRAME_GLOBAL, FRAME_MISSION, FRAME_GLOBAL_RELATIVE_ALT = 0, 2, 3
#: ``DO_CHANGE_SPEED``'s param1 (``SPEED_TYPE_GROUNDSPEED``) and param3 (-1: throttle unchanged).
SPEED_TYPE_GROUND, THROTTLE_UNCHANGED = 1, -1
#: QGroundControl's plan: firmware "generic" (any MAVLink autopilot), vehicle multirotor.
FIRMWARE_GENERIC, VEHICLE_QUADROTOR = 0, 2
#: Waypoints of one UAV at most (MAVLink mission sequence numbers are 16-bit).
MAX_WAYPOINTS = 65_000
#: Items of one mission at most (home included): ``seq`` is a uint16.
MAX_ITEMS = 65_535
#: A multirotor's documented speed range, m/s: ArduCopter's waypoint-navigation parameters
#: (libraries/AC_WPNav/AC_WPNav.cpp, ``@Range``): ``WPNAV_SPEED`` 10-2000 cm/s horizontally,
#: ``WPNAV_SPEED_UP`` 10-1000 cm/s climbing, ``WPNAV_SPEED_DN`` 10-500 cm/s descending. A
#: speed below ``SPEED_MIN`` is written as ``SPEED_MIN`` (ArduCopter ignores a slower change).
SPEED_MIN, SPEED_MAX, CLIMB_MAX, DESCENT_MAX = 0.1, 20.0, 10.0, 5.0
#: Default smallest change of planned speed that gets its own ``DO_CHANGE_SPEED``, m/s.
SPEED_STEP = 0.1
#: Decimal places of latitude and longitude written (1e-9 degrees is about 0.1 mm).
DEGREE_DIGITS = 9


@dataclass(frozen=True)
class Origin:
    """Where the scenario's origin is on the Earth: degrees, degrees, metres (ellipsoid)."""

    lat: float
    lon: float
    alt: float

    @classmethod
    def parse(cls, text: str) -> Origin:
        """``"LAT,LON,ALT"`` as given on the command line; one-line errors name ``--origin``."""
        parts = [p.strip() for p in text.split(",")]
        try:
            lat, lon, alt = (float(p) for p in parts)
        except ValueError:
            raise OptionError(
                f"--origin: expected LAT,LON,ALT (three numbers, e.g. 47.397742,8.545594,488), "
                f"got {text!r}"
            ) from None
        if not all(np.isfinite([lat, lon, alt])):
            raise OptionError(f"--origin: {text!r} is not finite")
        if not -90 <= lat <= 90:
            raise OptionError(f"--origin: latitude {lat:g} is outside [-90, 90]")
        if not -180 <= lon <= 180:
            raise OptionError(f"--origin: longitude {lon:g} is outside [-180, 180]")
        if not -1_000 <= alt <= 100_000:
            raise OptionError(f"--origin: altitude {alt:g} m is outside [-1000, 100000]")
        return cls(lat, lon, alt)


def simplify(points: np.ndarray, tolerance: float) -> np.ndarray:
    """Indices of the points Ramer-Douglas-Peucker keeps of the ``(k, d)`` polyline ``points``:
    the ends, and recursively the point farthest from the segment between two kept ones while
    it is farther than ``tolerance`` (the distance to the segment, as GEOS computes it)."""
    k = len(points)
    if k <= 2:
        return np.arange(k)
    keep = np.zeros(k, dtype=bool)
    keep[[0, -1]] = True
    stack = [(0, k - 1)]
    while stack:
        a, b = stack.pop()
        if b - a < 2:
            continue
        p, q = points[a], points[b]
        inner = points[a + 1 : b]
        v = q - p
        vv = float(v @ v)
        along = np.zeros(len(inner)) if vv == 0 else np.clip((inner - p) @ v / vv, 0.0, 1.0)
        gap = np.linalg.norm(inner - p - along[:, None] * v, axis=1)
        far = int(np.argmax(gap))
        if gap[far] > tolerance:
            m = a + 1 + far
            keep[m] = True
            stack += [(m, b), (a, m)]
    return np.flatnonzero(keep)


def resample(points: np.ndarray, times: np.ndarray, spacing: float) -> tuple[np.ndarray, ...]:
    """Points every ``spacing`` along the polyline (linear between recorded points), the
    start and the end included, with their times."""
    step = np.linalg.norm(np.diff(points, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(step)])
    if s[-1] == 0:
        return points[[0, -1]], times[[0, -1]]
    at = np.append(np.arange(0.0, s[-1], spacing), s[-1])
    if len(at) > 2 and s[-1] - at[-2] < 1e-9 * max(1.0, s[-1]):
        at = np.delete(at, -2)  # the last regular point is the end itself
    moving = np.concatenate([[True], step > 0])  # interp needs increasing s
    sampled = np.column_stack([np.interp(at, s[moving], c[moving]) for c in points.T])
    return sampled, np.interp(at, s[moving], times[moving])


@dataclass
class Waypoints:
    """One UAV's mission: times, local East-North-Up metres and geodetic coordinates, and
    the smallest change of planned speed written (``speed_step``, m/s)."""

    uav: int
    t: np.ndarray
    enu: np.ndarray
    geodetic: np.ndarray
    home: np.ndarray
    speed_step: float = SPEED_STEP

    @property
    def durations(self) -> np.ndarray:
        """Seconds of each leg (``k - 1`` of them)."""
        return np.diff(self.t)

    def _rate(self, distance: np.ndarray) -> np.ndarray:
        dt = self.durations
        return np.divide(distance, dt, out=np.zeros_like(distance), where=dt > 0)

    @property
    def speeds(self) -> np.ndarray:
        """Planned horizontal speed of each leg, m/s: its East-North length over its time."""
        return self._rate(np.linalg.norm(np.diff(self.enu[:, :2], axis=0), axis=1))

    @property
    def climbs(self) -> np.ndarray:
        """Planned vertical rate of each leg, m/s (up positive)."""
        return self._rate(np.diff(self.enu[:, 2]))

    def speed_changes(self) -> list[tuple[int, float]]:
        """``(i, speed)`` of every ``DO_CHANGE_SPEED``, written before waypoint ``i``: the
        first leg's speed, then each leg's that differs from the last written by more than
        `speed_step` (speeds rounded to 0.01 m/s, at least `SPEED_MIN`)."""
        out: list[tuple[int, float]] = []
        for i, v in enumerate(self.speeds.tolist(), start=1):
            value = round(max(v, SPEED_MIN), 2)
            if not out or abs(value - out[-1][1]) > self.speed_step + 1e-9:
                out.append((i, value))
        return out

    @property
    def mean_speed(self) -> float:
        """The whole path's horizontal length over its time (at least `SPEED_MIN`), m/s."""
        total = float(self.t[-1] - self.t[0]) if len(self.t) > 1 else 0.0
        length = float(self.speeds @ self.durations) if total > 0 else 0.0
        return max(length / total if total > 0 else 0.0, SPEED_MIN)


def speed_warning(missions: list[Waypoints]) -> str | None:
    """One line naming the fastest legs beyond a multirotor's range (`SPEED_MAX`,
    `CLIMB_MAX`, `DESCENT_MAX`), or None when every leg is within it."""
    worst: dict[str, tuple[float, int, int]] = {}
    for m in missions:
        for kind, values in (
            ("horizontally", m.speeds),
            ("climbing", m.climbs),
            ("descending", -m.climbs),
        ):
            if len(values) and values.max() > worst.get(kind, (-math.inf, 0, 0))[0]:
                leg = int(values.argmax())
                worst[kind] = (float(values[leg]), m.uav, leg + 1)
    limits = {"horizontally": SPEED_MAX, "climbing": CLIMB_MAX, "descending": DESCENT_MAX}
    over = [
        f"{v:.3g} m/s {kind} (UAV {uav}, leg {leg})"
        for kind, (v, uav, leg) in worst.items()
        if v > limits[kind]
    ]
    if not over:
        return None
    return (
        f"planned speeds beyond a multirotor's range: {', '.join(over)}; ArduCopter's mission "
        f"speeds end at {SPEED_MAX:g} m/s horizontally (WPNAV_SPEED), {CLIMB_MAX:g} m/s up "
        f"(WPNAV_SPEED_UP), {DESCENT_MAX:g} m/s down (WPNAV_SPEED_DN); is the scale (metres per "
        "scenario unit) right?"
    )


def _pymap3d() -> Any:
    try:
        import pymap3d
    except ImportError:
        raise missing_extra("swarmfield export needs pymap3d", "missions") from None
    return pymap3d


def enu_of(result: Result, scale: float, altitude: float) -> np.ndarray:
    """``(T, n, 3)`` local ENU metres of every recorded position: the scenario's axes times
    ``scale``, 2D flown at ``altitude`` above the origin, 3D lifted by it."""
    X = result.X * scale
    if X.shape[-1] == 2:
        return np.concatenate([X, np.full((*X.shape[:-1], 1), altitude)], axis=-1)
    return X + np.array([0.0, 0.0, altitude])


def waypoints(
    result: Result,
    origin: Origin,
    tolerance: float | None = None,
    spacing: float | None = None,
    scale: float = 1.0,
    altitude: float | None = None,
    speed_step: float = SPEED_STEP,
) -> list[Waypoints]:
    """Every UAV's thinned path on the Earth: equal ``spacing`` (metres) when given, else
    Ramer-Douglas-Peucker with ``tolerance`` metres (default 0.1 m). ``altitude`` defaults to
    10 m for a 2D run and 0 for a 3D one. ``speed_step`` (m/s) is the smallest change of
    planned speed given its own ``DO_CHANGE_SPEED`` (see the module's "Timing").

    Warns
    -----
    SpeedWarning
        Once, when a leg is faster than a multirotor's documented range ([`speed_warning`][]).

    Raises
    ------
    OptionError
        A spacing, tolerance, scale or speed step that is not positive, or more than
        `MAX_WAYPOINTS` waypoints (`MAX_ITEMS` items) for one UAV.
    """
    for name, value in (("--spacing", spacing), ("--tolerance", tolerance), ("--scale", scale)):
        if value is not None and not (np.isfinite(value) and value > 0):
            raise OptionError(f"{name}: must be a positive number of metres, got {value:g}")
    if not (np.isfinite(speed_step) and speed_step > 0):
        raise OptionError(f"--speed-step: must be a positive number of m/s, got {speed_step:g}")
    if spacing is not None and tolerance is not None:
        raise OptionError("--spacing and --tolerance: give one (equal spacing or RDP)")
    pm = _pymap3d()
    if altitude is None:
        altitude = 10.0 if result.scenario.dim == 2 else 0.0
    enu = enu_of(result, scale, altitude)
    out = []
    for i in range(result.scenario.n):
        path = enu[:, i]
        if spacing is not None:
            length = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
            if length / spacing + 2 > MAX_WAYPOINTS:
                raise OptionError(
                    f"--spacing: {spacing:g} m along UAV {i + 1}'s {length:.4g} m path makes more "
                    f"waypoints than a mission holds ({MAX_WAYPOINTS}); raise it"
                )
            points, times = resample(path, result.t, spacing)
        else:
            kept = simplify(path, 0.1 if tolerance is None else tolerance)
            points, times = path[kept], result.t[kept]
        if len(points) > MAX_WAYPOINTS:
            raise OptionError(
                f"UAV {i + 1}: {len(points)} waypoints, more than a mission holds "
                f"({MAX_WAYPOINTS}); raise --spacing or --tolerance"
            )
        lat, lon, alt = pm.enu2geodetic(*points.T, origin.lat, origin.lon, origin.alt)
        home = pm.enu2geodetic(*path[0, :2], 0.0, origin.lat, origin.lon, origin.alt)
        m = Waypoints(
            i + 1, times, points, np.column_stack([lat, lon, alt]), np.array(home), speed_step
        )
        if (items := len(_items(m)) + 1) > MAX_ITEMS:
            raise OptionError(
                f"UAV {i + 1}: {items} mission items, more than a mission holds ({MAX_ITEMS}); "
                "raise --spacing, --tolerance or --speed-step"
            )
        out.append(m)
    if (text := speed_warning(out)) is not None:
        warnings.warn(SpeedWarning(text), stacklevel=2)
    return out


def to_enu(geodetic: np.ndarray, origin: Origin) -> np.ndarray:
    """Geodetic ``(k, 3)`` points back to local ENU metres about ``origin`` (the inverse of
    the conversion [`waypoints`][] makes)."""
    pm = _pymap3d()
    e, n, u = pm.geodetic2enu(*geodetic.T, origin.lat, origin.lon, origin.alt)
    return np.column_stack([e, n, u])


def _deg(x: float) -> str:
    return f"{x:.{DEGREE_DIGITS}f}"


def csv_text(missions: list[Waypoints]) -> str:
    """All UAVs' waypoints as one CSV table."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(["uav", "seq", "t", "east", "north", "up", "lat", "lon", "alt"])
    for m in missions:
        for k, (t, p, g) in enumerate(zip(m.t, m.enu, m.geodetic, strict=True)):
            writer.writerow(
                [
                    m.uav,
                    k,
                    f"{t:.6g}",
                    *(f"{v:.4f}" for v in p),
                    _deg(g[0]),
                    _deg(g[1]),
                    f"{g[2]:.4f}",
                ]
            )
    return buf.getvalue()


class Item(NamedTuple):
    """One mission item as the files hold it: latitude and longitude in degrees, altitude in
    metres above home (zeros for a command without a position)."""

    command: int
    frame: int
    params: tuple[float, float, float, float]
    lat: float
    lon: float
    alt: float


def _items(m: Waypoints) -> list[Item]:
    """The take-off, then the waypoints with a ``DO_CHANGE_SPEED`` before each leg whose
    speed changes ([`Waypoints.speed_changes`][swarmfield.export.missions.Waypoints])."""
    rel = m.geodetic[:, 2] - m.home[2]
    zero = (0.0, 0.0, 0.0, 0.0)
    out = [Item(NAV_TAKEOFF, FRAME_GLOBAL_RELATIVE_ALT, zero, m.home[0], m.home[1], rel[0])]
    changes = dict(m.speed_changes())
    for i, (g, r) in enumerate(zip(m.geodetic.tolist(), rel.tolist(), strict=True)):
        if i in changes:
            speed = (float(SPEED_TYPE_GROUND), changes[i], float(THROTTLE_UNCHANGED), 0.0)
            out.append(Item(DO_CHANGE_SPEED, FRAME_MISSION, speed, 0.0, 0.0, 0.0))
        out.append(Item(NAV_WAYPOINT, FRAME_GLOBAL_RELATIVE_ALT, zero, g[0], g[1], r))
    return out


def _num(x: float) -> str:
    return "0" if x == 0 else f"{x:.8g}"


def _wpl_row(seq: int, current: int, item: Item) -> str:
    head = [str(seq), str(current), str(item.frame), str(item.command)]
    return "\t".join(
        [*head, *map(_num, item.params), _deg(item.lat), _deg(item.lon), f"{item.alt:.4f}", "1"]
    )


def wpl_text(m: Waypoints) -> str:
    """One UAV's mission as ``QGC WPL 110`` text (tab-separated; line 0 is home)."""
    zero = (0.0, 0.0, 0.0, 0.0)
    home = _wpl_row(0, 1, Item(NAV_WAYPOINT, FRAME_GLOBAL, zero, *m.home.tolist()))
    items = [_wpl_row(seq, 0, item) for seq, item in enumerate(_items(m), 1)]
    return "\n".join(["QGC WPL 110", home, *items]) + "\n"


def _plan_item(jump: int, item: Item) -> dict[str, Any]:
    out: dict[str, Any] = {
        "type": "SimpleItem",
        "autoContinue": True,
        "command": item.command,
        "doJumpId": jump,
        "frame": item.frame,
    }
    if item.command == DO_CHANGE_SPEED:
        out["params"] = [*item.params, 0, 0, 0]
        return out
    lat, lon = round(item.lat, DEGREE_DIGITS), round(item.lon, DEGREE_DIGITS)
    alt = round(item.alt, 4)
    out["params"] = [0, 0, 0, None, lat, lon, alt]
    return {**out, "Altitude": alt, "AltitudeMode": 1, "AMSLAltAboveTerrain": None}


def plan_json(m: Waypoints) -> str:
    """One UAV's mission as a QGroundControl ``.plan`` (JSON, plan version 1, mission 2);
    its cruise and hover speeds are the path's mean speed ([`Waypoints.mean_speed`][
    swarmfield.export.missions.Waypoints]), which QGroundControl uses for the take-off and
    its time estimates (every later leg has its own ``DO_CHANGE_SPEED``)."""
    items = [_plan_item(jump, item) for jump, item in enumerate(_items(m), start=1)]
    speed = round(m.mean_speed, 3)
    plan = {
        "fileType": "Plan",
        "version": 1,
        "groundStation": "QGroundControl",
        "mission": {
            "version": 2,
            "firmwareType": FIRMWARE_GENERIC,
            "vehicleType": VEHICLE_QUADROTOR,
            "globalPlanAltitudeMode": 1,
            "cruiseSpeed": speed,
            "hoverSpeed": speed,
            "plannedHomePosition": [
                round(float(m.home[0]), DEGREE_DIGITS),
                round(float(m.home[1]), DEGREE_DIGITS),
                round(float(m.home[2]), 4),
            ],
            "items": items,
        },
        "geoFence": {"version": 2, "circles": [], "polygons": []},
        "rallyPoints": {"version": 2, "points": []},
    }
    return json.dumps(plan, indent=2, allow_nan=False) + "\n"


def mission_files(missions: list[Waypoints], fmt: str) -> dict[str, str]:
    """File name -> text of every file of format ``fmt`` (one of `FORMATS`)."""
    if fmt == "csv":
        return {"waypoints.csv": csv_text(missions)}
    if fmt == "qgc-wpl":
        return {f"uav-{m.uav}.waypoints": wpl_text(m) for m in missions}
    if fmt == "qgc-plan":
        return {f"uav-{m.uav}.plan": plan_json(m) for m in missions}
    raise OptionError(f"--format: {fmt!r} is not one of {', '.join(FORMATS)}")
