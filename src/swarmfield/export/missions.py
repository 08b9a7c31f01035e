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
    altitudes relative to home (``MAV_FRAME_GLOBAL_RELATIVE_ALT``).
``qgc-plan``
    ``uav-<i>.plan``: QGroundControl's JSON plan (docs.qgroundcontrol.com, "Plan File
    Format") with the same items.

Needs the ``missions`` extra (pymap3d).
"""

from __future__ import annotations

import csv
import io
import json
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from swarmfield.errors import OptionError, missing_extra

if TYPE_CHECKING:
    from swarmfield.results.result import Result

FORMATS = ("csv", "qgc-plan", "qgc-wpl")
#: MAVLink commands and frames used (common.xml).
NAV_WAYPOINT, NAV_TAKEOFF = 16, 22
FRAME_GLOBAL, FRAME_GLOBAL_RELATIVE_ALT = 0, 3
#: QGroundControl's plan: firmware "generic" (any MAVLink autopilot), vehicle multirotor.
FIRMWARE_GENERIC, VEHICLE_QUADROTOR = 0, 2
#: Waypoints of one UAV at most (MAVLink mission sequence numbers are 16-bit).
MAX_WAYPOINTS = 65_000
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
    """One UAV's mission: times, local East-North-Up metres and geodetic coordinates."""

    uav: int
    t: np.ndarray
    enu: np.ndarray
    geodetic: np.ndarray
    home: np.ndarray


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
) -> list[Waypoints]:
    """Every UAV's thinned path on the Earth: equal ``spacing`` (metres) when given, else
    Ramer-Douglas-Peucker with ``tolerance`` metres (default 0.1 m). ``altitude`` defaults to
    10 m for a 2D run and 0 for a 3D one.

    Raises
    ------
    OptionError
        A spacing, tolerance or scale that is not positive, or more than
        `MAX_WAYPOINTS` waypoints for one UAV.
    """
    for name, value in (("--spacing", spacing), ("--tolerance", tolerance), ("--scale", scale)):
        if value is not None and not (np.isfinite(value) and value > 0):
            raise OptionError(f"{name}: must be a positive number of metres, got {value:g}")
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
        out.append(
            Waypoints(i + 1, times, points, np.column_stack([lat, lon, alt]), np.array(home))
        )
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


def _items(m: Waypoints) -> list[tuple[int, int, float, float, float]]:
    """``(command, frame, lat, lon, altitude above home)`` of the take-off and waypoints."""
    rel = m.geodetic[:, 2] - m.home[2]
    first = (NAV_TAKEOFF, FRAME_GLOBAL_RELATIVE_ALT, m.home[0], m.home[1], float(rel[0]))
    rest = [
        (NAV_WAYPOINT, FRAME_GLOBAL_RELATIVE_ALT, float(g[0]), float(g[1]), float(r))
        for g, r in zip(m.geodetic, rel, strict=True)
    ]
    return [first, *rest]


def _wpl_row(
    seq: int, current: int, frame: int, cmd: int, lat: float, lon: float, alt: float
) -> str:
    head = [seq, current, frame, cmd, 0, 0, 0, 0]
    return "\t".join([*map(str, head), _deg(lat), _deg(lon), f"{alt:.4f}", "1"])


def wpl_text(m: Waypoints) -> str:
    """One UAV's mission as ``QGC WPL 110`` text (tab-separated; line 0 is home)."""
    home = _wpl_row(0, 1, FRAME_GLOBAL, NAV_WAYPOINT, *m.home)
    items = [_wpl_row(seq, 0, f, c, *rest) for seq, (c, f, *rest) in enumerate(_items(m), 1)]
    return "\n".join(["QGC WPL 110", home, *items]) + "\n"


def plan_json(m: Waypoints, cruise_speed: float, hover_speed: float) -> str:
    """One UAV's mission as a QGroundControl ``.plan`` (JSON, plan version 1, mission 2)."""
    items = []
    for jump, (cmd, frame, lat, lon, alt) in enumerate(_items(m), start=1):
        items.append(
            {
                "type": "SimpleItem",
                "autoContinue": True,
                "command": cmd,
                "doJumpId": jump,
                "frame": frame,
                "params": [
                    0,
                    0,
                    0,
                    None,
                    round(lat, DEGREE_DIGITS),
                    round(lon, DEGREE_DIGITS),
                    round(alt, 4),
                ],
                "Altitude": round(alt, 4),
                "AltitudeMode": 1,
                "AMSLAltAboveTerrain": None,
            }
        )
    plan = {
        "fileType": "Plan",
        "version": 1,
        "groundStation": "QGroundControl",
        "mission": {
            "version": 2,
            "firmwareType": FIRMWARE_GENERIC,
            "vehicleType": VEHICLE_QUADROTOR,
            "globalPlanAltitudeMode": 1,
            "cruiseSpeed": cruise_speed,
            "hoverSpeed": hover_speed,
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


def mission_files(result: Result, missions: list[Waypoints], fmt: str, scale: float) -> dict:
    """File name -> text of every file of format ``fmt``."""
    if fmt == "csv":
        return {"waypoints.csv": csv_text(missions)}
    if fmt == "qgc-wpl":
        return {f"uav-{m.uav}.waypoints": wpl_text(m) for m in missions}
    speeds = np.linalg.norm(result.u, axis=-1) * scale
    cruise = round(float(np.median(speeds)), 3) if speeds.size else 1.0
    return {f"uav-{m.uav}.plan": plan_json(m, cruise, cruise) for m in missions}
