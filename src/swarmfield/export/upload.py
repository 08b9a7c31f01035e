"""Missions sent to a vehicle over MAVLink and read back: the Mission Protocol
(mavlink.io/en/services/mission.html), spoken through pymavlink.

Upload ("Upload a Mission to the Vehicle"): once the vehicle's ``HEARTBEAT`` is heard (this
ground station sends its own every second, so that a vehicle waiting for one learns where to
answer), it sends ``MISSION_COUNT``; the vehicle asks for each item with
``MISSION_REQUEST_INT`` (or the legacy ``MISSION_REQUEST``, answered the same way, as the
protocol asks), receives it as ``MISSION_ITEM_INT`` and ends with ``MISSION_ACK``. Download
("Download a Mission from the Vehicle"): ``MISSION_REQUEST_LIST``, the vehicle's
``MISSION_COUNT``, a ``MISSION_REQUEST_INT`` and ``MISSION_ITEM_INT`` per item, and this
station's ``MISSION_ACK``.

Timeouts and retries ("Timeouts and Retries"): a message that needs an answer is sent again
when none came within the timeout, 1.5 s (`TIMEOUT`), 250 ms for mission items
(`ITEM_TIMEOUT`), at most 5 times (`RETRIES`); then the operation fails
([`VehicleTimeoutError`][swarmfield.errors.VehicleTimeoutError]). A ``MISSION_ACK`` carrying
an error ends it ([`VehicleRefusedError`][swarmfield.errors.VehicleRefusedError]), except
``MAV_MISSION_INVALID_SEQUENCE``: out-of-sequence messages are recoverable ("Errors/
Completion"). An item received out of sequence is dropped and asked for again.

What is sent: the exported file's items in order ([`read_mission`][]), latitude and longitude
as degrees times 10^7 in the ``_INT`` frames (``MAV_FRAME_GLOBAL_RELATIVE_ALT_INT``, ...), as
the protocol's "Frames & Positional Information" asks. ArduPilot keeps the vehicle's home at
sequence number 0 ("Implementations", ArduPilot), so a vehicle whose heartbeat names
``MAV_AUTOPILOT_ARDUPILOTMEGA`` gets the mission's home first, as the ``QGC WPL`` file's line
0; any other (PX4) gets the items from 0.

What is compared, item for item ([`difference`][]): command, autocontinue, position (the
integers exactly), altitude within `ALT_TOLERANCE` (ArduPilot stores centimetres), params 1-4
as float32 (a parameter sent as NaN, MAVLink's "unset", is not compared), and the frame, global
frames equal to their ``_INT`` variants; the frame of a command without a position
(``MAV_FRAME_MISSION``) is not compared (ArduPilot answers 0 there). Item 0 of an ArduPilot
vehicle is its own home and is not compared.

Needs the ``missions`` extra (pymavlink).
"""

from __future__ import annotations

import functools
import json
import math
import re
import socket
import struct
import time
import warnings
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from swarmfield.errors import (
    MissionMismatchError,
    OptionError,
    RunFolderError,
    SpeedWarning,
    VehicleError,
    VehicleRefusedError,
    VehicleTimeoutError,
    missing_extra,
)
from swarmfield.export.missions import DO_CHANGE_SPEED, FRAME_MISSION, NAV_WAYPOINT, SPEED_MAX

#: The protocol's recommended timeouts, seconds, and most resends ("Timeouts and Retries").
TIMEOUT, ITEM_TIMEOUT, RETRIES = 1.5, 0.25, 5
#: This ground station's system and component ids (``MAV_COMP_ID_MISSIONPLANNER``).
GCS_SYSTEM, GCS_COMPONENT = 255, 190
#: MAVLink values used (common.xml): ``MAV_TYPE``, ``MAV_AUTOPILOT``, ``MAV_STATE``.
MAV_TYPE_GCS, MAV_AUTOPILOT_ARDUPILOTMEGA, MAV_AUTOPILOT_INVALID, MAV_STATE_ACTIVE = 6, 3, 8, 4
#: ``MAV_MISSION_RESULT`` values used, and ``MAV_MISSION_TYPE_MISSION``.
MAV_MISSION_ACCEPTED, MAV_MISSION_INVALID_SEQUENCE, MISSION_TYPE_MISSION = 0, 13, 0
#: Global frames and their ``_INT`` variants (latitude, longitude in degrees times 10^7).
INT_FRAME = {0: 5, 3: 6, 10: 11}
GLOBAL_FRAMES = frozenset({0, 3, 5, 6, 10, 11})
#: The largest finite float32 (MAVLink's ``float``).
FLOAT32_MAX = 3.4028234663852886e38
#: How far a vehicle may move a stored altitude (ArduPilot keeps centimetres), metres.
ALT_TOLERANCE = 0.01
#: The connections accepted: pymavlink's network links (``udp`` listens, as ``udpin``).
URL_FORMS = (
    "udpin:HOST:PORT (listen, e.g. udpin:0.0.0.0:14550), udpout:HOST:PORT, "
    "tcp:HOST:PORT (e.g. ArduPilot SITL's tcp:127.0.0.1:5760) or tcpin:HOST:PORT"
)
_URL = re.compile(r"(udp|udpin|udpout|tcp|tcpin):([A-Za-z0-9._-]+):([0-9]{1,5})")
_MISSION_FILE = re.compile(r"uav-([0-9]+)\.(plan|waypoints)")
_FORMAT_OF = {"plan": "qgc-plan", "waypoints": "qgc-wpl"}


def _mavutil() -> Any:
    try:
        from pymavlink import mavutil
    except ImportError:
        raise missing_extra("swarmfield upload needs pymavlink", "missions") from None
    return mavutil


def _name(enum: str, value: int) -> str:
    """``value``'s name in the MAVLink enum ``enum`` (e.g. ``MAV_MISSION_NO_SPACE``)."""
    entry = _mavutil().mavlink.enums.get(enum, {}).get(value)
    return entry.name if entry is not None else f"{enum} {value}"


def _autopilot(value: int) -> str:
    """A ``MAV_AUTOPILOT`` value's name as users know it (ArduPilot, PX4, ...)."""
    known = {MAV_AUTOPILOT_ARDUPILOTMEGA: "ArduPilot", 12: "PX4"}
    return known.get(value) or _name("MAV_AUTOPILOT", value).removeprefix("MAV_AUTOPILOT_")


def _f32(x: float) -> float:
    """``x`` as MAVLink carries it (IEEE float32)."""
    return float(struct.unpack("<f", struct.pack("<f", x))[0]) if math.isfinite(x) else x


@dataclass(frozen=True)
class MissionItem:
    """One mission item as ``MISSION_ITEM_INT`` carries it (without its sequence number)."""

    command: int
    frame: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float
    autocontinue: int = 1

    @classmethod
    def read(
        cls, frame: Any, command: Any, params: Any, autocontinue: Any, where: str
    ) -> MissionItem:
        """An item from a file's fields: ``params`` are the seven parameters (None for
        unset), the 5th and 6th latitude and longitude in degrees for a global frame.

        Raises
        ------
        RunFolderError
            A field of the wrong type or range, naming ``where``.
        """
        frame, command = _integer(frame, "frame", where, 255), _integer(command, "command", where)
        autocontinue = _integer(autocontinue, "autocontinue", where, 1)
        if not isinstance(params, list) or len(params) != 7:
            raise RunFolderError(f"{where}: expected 7 parameters, got {params!r:.60}")
        p = []
        for value in params:
            if value is not None and (
                isinstance(value, bool)
                or not isinstance(value, float | int)
                or abs(value) > FLOAT32_MAX  # NaN passes: MAVLink's "unset"
            ):
                raise RunFolderError(f"{where}: parameter {value!r:.30} is not a float32")
            p.append(math.nan if value is None else float(value))
        if frame in GLOBAL_FRAMES:
            lat, lon = p[4], p[5]
            if not (-90 <= lat <= 90 and -180 <= lon <= 180):  # NaN fails too
                raise RunFolderError(f"{where}: latitude {lat:g}, longitude {lon:g} out of range")
            x, y, frame = round(lat * 1e7), round(lon * 1e7), INT_FRAME.get(frame, frame)
        else:
            x, y = (round(v) if math.isfinite(v) else 0 for v in p[4:6])
            if not all(-(2**31) <= v < 2**31 for v in (x, y)):
                raise RunFolderError(f"{where}: parameters 5 and 6 do not fit in int32")
        z = p[6] if math.isfinite(p[6]) else 0.0
        return cls(command, frame, *p[:4], x, y, z, autocontinue)

    @classmethod
    def of_message(cls, m: Any) -> MissionItem:
        """The item a ``MISSION_ITEM_INT`` (or legacy float ``MISSION_ITEM``) holds."""
        x, y = m.x, m.y
        if m.get_type() == "MISSION_ITEM":
            scale = 1e7 if m.frame in GLOBAL_FRAMES else 1.0
            x, y = round(x * scale), round(y * scale)
        params = (m.param1, m.param2, m.param3, m.param4)
        return cls(m.command, m.frame, *params, int(x), int(y), m.z, m.autocontinue)

    def fields(self) -> tuple[Any, ...]:
        """``frame, command, current, autocontinue, param1..4, x, y, z`` as
        ``mission_item_int_send`` takes them after the target and sequence number."""
        params = (self.param1, self.param2, self.param3, self.param4)
        return (self.frame, self.command, 0, self.autocontinue, *params, self.x, self.y, self.z)


def _integer(value: Any, what: str, where: str, top: int = 65_535) -> int:
    if isinstance(value, float) and value.is_integer():
        value = int(value)
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= top:
        raise RunFolderError(f"{where}: {what} {value!r:.30} is not an integer in [0, {top}]")
    return value


@dataclass(frozen=True)
class Mission:
    """A mission read from an exported file: its home (a ``NAV_WAYPOINT`` in
    ``MAV_FRAME_GLOBAL_INT``, altitude above the ellipsoid), its items, and the file."""

    home: MissionItem
    items: tuple[MissionItem, ...]
    source: Path

    def for_autopilot(self, autopilot: int) -> list[MissionItem]:
        """The items in the order sent to a vehicle of ``autopilot`` (``MAV_AUTOPILOT``):
        the home first for ArduPilot, which keeps it at sequence number 0."""
        first = [self.home] if autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA else []
        return [*first, *self.items]

    def fastest(self) -> tuple[float, int] | None:
        """The highest ``DO_CHANGE_SPEED`` speed (m/s) and its item's place in the file
        (1 is the first item after home), or None without one."""
        speeds = [
            (i.param2, k) for k, i in enumerate(self.items, 1) if i.command == DO_CHANGE_SPEED
        ]
        return max(speeds) if speeds else None


def _read_wpl(path: Path, text: str) -> Mission:
    lines = text.splitlines()
    if not lines or lines[0].strip() != "QGC WPL 110":
        first = lines[0].strip() if lines else ""
        raise RunFolderError(f"{path}: not a QGC WPL 110 file (first line {first!r:.40})")
    rows: list[MissionItem] = []
    for n, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        f = line.split()
        where = f"{path}:{n}"
        try:
            if len(f) != 12:
                raise ValueError
            seq, params = int(f[0]), [float(v) for v in f[4:11]]
            frame, command, auto = int(f[2]), int(f[3]), int(f[11])
        except ValueError:
            raise RunFolderError(f"{where}: not a mission item (12 fields): {line!r:.60}") from None
        if seq != len(rows):
            raise RunFolderError(f"{where}: item {seq} where item {len(rows)} belongs")
        rows.append(MissionItem.read(frame, command, params, auto, where))
    if not rows:
        raise RunFolderError(f"{path}: no home line (item 0)")
    return Mission(rows[0], tuple(rows[1:]), path)


def _read_plan(path: Path, text: str) -> Mission:
    try:
        plan = json.loads(text)
    except ValueError as err:
        raise RunFolderError(f"{path}: not JSON ({err})") from None
    mission = plan.get("mission") if isinstance(plan, dict) else None
    if not isinstance(mission, dict) or plan.get("fileType") != "Plan":
        raise RunFolderError(f"{path}: not a QGroundControl plan (fileType Plan with a mission)")
    home = mission.get("plannedHomePosition")
    if not (isinstance(home, list) and len(home) == 3):
        raise RunFolderError(f"{path}: mission.plannedHomePosition is not [lat, lon, alt]")
    home_item = MissionItem.read(0, NAV_WAYPOINT, [0, 0, 0, 0, *home], 1, f"{path}: home")
    items = mission.get("items")
    if not isinstance(items, list):
        raise RunFolderError(f"{path}: mission.items is not a list")
    out = []
    for k, item in enumerate(items, start=1):
        where = f"{path}: item {k}"
        kind = item.get("type") if isinstance(item, dict) else type(item).__name__
        if kind != "SimpleItem":
            raise RunFolderError(f"{where} is a {kind!r:.30}; only SimpleItems can be sent")
        auto = item.get("autoContinue", True)
        out.append(
            MissionItem.read(
                item.get("frame"), item.get("command"), item.get("params"), int(auto is True), where
            )
        )
    return Mission(home_item, tuple(out), path)


def read_mission(path: str | Path) -> Mission:
    """The mission of an exported ``uav-<i>.waypoints`` (``QGC WPL 110``) or ``uav-<i>.plan``
    (QGroundControl plan of SimpleItems) file.

    Raises
    ------
    RunFolderError
        The file cannot be read, or is not such a mission (one line naming the place).
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise RunFolderError(
            f"{path}: cannot read ({getattr(err, 'strerror', None) or err})"
        ) from None
    if path.suffix == ".plan":
        return _read_plan(path, text)
    return _read_wpl(path, text)


def _uav_files(folder: Path) -> dict[str, dict[int, Path]]:
    out: dict[str, dict[int, Path]] = {"qgc-plan": {}, "qgc-wpl": {}}
    if folder.is_dir():
        for p in folder.iterdir():
            if (m := _MISSION_FILE.fullmatch(p.name)) and p.is_file():
                out[_FORMAT_OF[m[2]]][int(m[1])] = p
    return out


def _spans(numbers: Iterable[int]) -> str:
    """``1-3, 5`` for 1, 2, 3, 5."""
    spans: list[list[int]] = []
    for n in sorted(numbers):
        if spans and n == spans[-1][1] + 1:
            spans[-1][1] = n
        else:
            spans.append([n, n])
    return ", ".join(f"{a}" if a == b else f"{a}-{b}" for a, b in spans)


def find_mission(folder: str | Path, uav: int) -> Path:
    """UAV ``uav``'s exported mission file: in ``folder`` itself (a folder ``export --out``
    wrote), else in its ``missions-qgc-plan/`` or ``missions-qgc-wpl/`` (a run folder).

    Raises
    ------
    RunFolderError
        No exported ``.plan`` or ``.waypoints`` mission there.
    OptionError
        ``uav`` has no mission there, or has one in both formats (which one to send is then
        the user's choice: the message says how to name it).
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise RunFolderError(f"{folder}: {'not a folder' if folder.exists() else 'no such folder'}")
    found = {fmt: files for fmt, files in _uav_files(folder).items() if files}
    if not found:
        sub = {fmt: _uav_files(folder / f"missions-{fmt}")[fmt] for fmt in ("qgc-plan", "qgc-wpl")}
        found = {fmt: files for fmt, files in sub.items() if files}
    if not found:
        csv = any((folder / p).exists() for p in ("waypoints.csv", "missions-csv"))
        raise RunFolderError(
            f"{folder}: no exported mission (uav-K.plan or uav-K.waypoints, here or in "
            f"missions-qgc-plan/ or missions-qgc-wpl/{'; a CSV has no items to send' * csv}); "
            f"write one with: swarmfield export {folder} --origin LAT,LON,ALT --format qgc-plan"
        )
    having = {fmt: files[uav] for fmt, files in found.items() if uav in files}
    if not having:
        held = set().union(*(set(files) for files in found.values()))
        raise OptionError(f"--uav: UAV {uav} has no mission in {folder} (UAVs {_spans(held)} do)")
    if len(having) > 1:
        plan, wpl = having["qgc-plan"], having["qgc-wpl"]
        if plan.parent == wpl.parent:
            raise OptionError(f"{folder}: holds both {plan.name} and {wpl.name}; keep one")
        raise OptionError(
            f"{folder}: UAV {uav}'s mission is in both missions-qgc-plan/ and "
            f"missions-qgc-wpl/; name the one to send, e.g. {plan.parent}"
        )
    return next(iter(having.values()))


def parse_connection(url: str) -> str:
    """``url`` checked as one of `URL_FORMS` (anything else pymavlink would open as a serial
    device or a log file).

    Raises
    ------
    OptionError
        Naming ``--connection`` and the accepted forms.
    """
    m = _URL.fullmatch(url.strip())
    if not m or not 0 < int(m[3]) < 65_536:
        raise OptionError(f"--connection: expected {URL_FORMS}; got {url!r}")
    return url.strip()


@dataclass
class UploadReport:
    """What an upload did: the vehicle (system, component, autopilot name), the items sent
    and read back in sequence order, and how many messages had to be sent again."""

    connection: str
    system: int
    component: int
    autopilot: str
    sent: list[MissionItem]
    received: list[MissionItem]
    resends: int
    #: Whether item 0 is the vehicle's own home (ArduPilot), left out of the comparison.
    home_is_vehicles: bool


class _Link:
    """One MAVLink connection speaking the ground station's side of the mission protocol."""

    def __init__(self, url: str, timeout: float, retries: int) -> None:
        mavutil = _mavutil()
        host = url.split(":")[1]
        try:
            socket.getaddrinfo(host, None)
        except OSError:
            raise VehicleError(f"--connection {url}: unknown host {host!r}") from None
        try:
            self.conn = mavutil.mavlink_connection(
                url, source_system=GCS_SYSTEM, source_component=GCS_COMPONENT, retries=0
            )
        except OSError as err:
            raise VehicleError(f"--connection {url}: {err.strerror or err}") from None
        self.conn.handle_eof = self.conn.handle_disconnect = self._closed  # no reconnect loop
        self.url, self.timeout, self.retries = url, timeout, retries
        self.item_timeout = min(ITEM_TIMEOUT, timeout)
        self.target: tuple[int, int] | None = None
        self.autopilot, self.resends, self.said = MAV_AUTOPILOT_INVALID, 0, ""
        self._beat = -math.inf

    def _closed(self) -> None:
        raise VehicleError(f"{self.url}: the vehicle closed the connection")

    def close(self) -> None:
        self.conn.close()

    def _vehicle(self) -> str:
        return f"vehicle {self.target[0]}" if self.target else "the vehicle"

    def _heartbeat(self) -> None:
        """This station's ``HEARTBEAT`` (a GCS, no autopilot), once a second."""
        if (now := time.monotonic()) - self._beat >= 1.0:
            self.conn.mav.heartbeat_send(
                MAV_TYPE_GCS, MAV_AUTOPILOT_INVALID, 0, 0, MAV_STATE_ACTIVE
            )
            self._beat = now

    def _receive(self, types: list[str], deadline: float) -> Any | None:
        """The next message of ``types`` from the target, addressed to this station, about
        the flight plan; None at ``deadline``. A ``STATUSTEXT`` is kept for error messages."""
        while (left := deadline - time.monotonic()) > 0:
            self._heartbeat()
            m = self.conn.recv_match(
                type=[*types, "STATUSTEXT"], blocking=True, timeout=min(left, 0.1)
            )
            if m is None:
                continue
            if self.target and (m.get_srcSystem(), m.get_srcComponent()) != self.target:
                continue
            if getattr(m, "target_system", GCS_SYSTEM) not in (0, GCS_SYSTEM):
                continue
            if getattr(m, "mission_type", MISSION_TYPE_MISSION) != MISSION_TYPE_MISSION:
                continue
            if m.get_type() == "STATUSTEXT":
                self.said = str(m.text).strip()
                continue
            return m
        return None

    def connect(self, wait: float, system: int | None) -> None:
        """Wait up to ``wait`` s for an autopilot's ``HEARTBEAT`` (of ``system`` if given);
        it becomes the target."""
        deadline = time.monotonic() + wait
        while (m := self._receive(["HEARTBEAT"], deadline)) is not None:
            if m.autopilot == MAV_AUTOPILOT_INVALID or m.type == MAV_TYPE_GCS:
                continue  # a ground station, a camera, a gimbal
            if system is None or m.get_srcSystem() == system:
                self.target, self.autopilot = (m.get_srcSystem(), m.get_srcComponent()), m.autopilot
                return
        who = "a vehicle" if system is None else f"vehicle {system}"
        raise VehicleTimeoutError(
            f"no heartbeat from {who} on {self.url} within {wait:g} s; is it running, and does "
            "the URL face it (udpin listens for a vehicle that sends, udpout sends to one that "
            "listens)?"
        )

    def _answered(self, m: Any, what: str) -> bool:
        """Whether ``m`` may end the wait: a ``MISSION_ACK`` with an error raises, except an
        out-of-sequence one (recoverable: keep waiting)."""
        if m.get_type() != "MISSION_ACK" or m.type == MAV_MISSION_ACCEPTED:
            return True
        if m.type == MAV_MISSION_INVALID_SEQUENCE:
            return False
        said = f" (its last status text: {self.said!r})" if self.said else ""
        raise VehicleRefusedError(
            f"{self._vehicle()} refused the mission on {what}: "
            f"{_name('MAV_MISSION_RESULT', m.type)}{said}"
        )

    def _ask(
        self,
        send: Callable[[], None],
        types: list[str],
        timeout: float,
        what: str,
        wanted: Callable[[Any], bool] = lambda m: True,
    ) -> Any:
        """``send()``, again after each ``timeout`` without an answer (`retries` times at
        most), until a message of ``types`` arrives that is ``wanted``."""
        for attempt in range(self.retries + 1):
            if attempt:
                self.resends += 1
            send()
            deadline = time.monotonic() + timeout
            while (m := self._receive(types, deadline)) is not None:
                if self._answered(m, what) and wanted(m):
                    return m
        raise VehicleTimeoutError(
            f"{self._vehicle()} did not answer {what} on {self.url} (sent {self.retries + 1} "
            f"times, {timeout:g} s apart)"
        )

    def _send_count(self, count: int) -> None:
        assert self.target is not None
        self.conn.mav.mission_count_send(*self.target, count)

    def _send_item(self, items: list[MissionItem], seq: int) -> None:
        assert self.target is not None
        self.conn.mav.mission_item_int_send(*self.target, seq, *items[seq].fields())

    def _request_list(self) -> None:
        assert self.target is not None
        self.conn.mav.mission_request_list_send(*self.target)

    def _request_item(self, seq: int) -> None:
        assert self.target is not None
        self.conn.mav.mission_request_int_send(*self.target, seq)

    def send_mission(self, items: list[MissionItem]) -> None:
        """The upload: ``MISSION_COUNT``, then each item asked for, to the ``MISSION_ACK``."""
        count, top, self.said = len(items), -1, ""
        send = functools.partial(self._send_count, count)
        what, timeout = "MISSION_COUNT", self.timeout
        asks = ["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"]
        while True:
            m = self._ask(send, asks, timeout, what)
            if m.get_type() == "MISSION_ACK":
                if top == count - 1:
                    return
                raise VehicleError(f"{self._vehicle()} accepted {top + 1} of {count} items")
            if not 0 <= m.seq < count:
                raise VehicleError(f"{self._vehicle()} asked for item {m.seq} of {count}")
            send = functools.partial(self._send_item, items, m.seq)
            what, timeout, top = f"MISSION_ITEM_INT {m.seq}", self.item_timeout, max(top, m.seq)

    def download(self) -> list[MissionItem]:
        """The download: ``MISSION_REQUEST_LIST``, ``MISSION_COUNT``, each item asked for,
        then this station's ``MISSION_ACK``."""
        assert self.target is not None
        self.said = ""
        count = self._ask(
            self._request_list,
            ["MISSION_COUNT", "MISSION_ACK"],
            self.timeout,
            "MISSION_REQUEST_LIST",
            lambda m: m.get_type() == "MISSION_COUNT",
        ).count
        out = []
        for seq in range(count):
            m = self._ask(
                functools.partial(self._request_item, seq),
                ["MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_ACK"],
                self.item_timeout,
                f"MISSION_REQUEST_INT {seq}",
                functools.partial(_item_number, seq),
            )
            out.append(MissionItem.of_message(m))
        self.conn.mav.mission_ack_send(*self.target, MAV_MISSION_ACCEPTED)
        return out


def _item_number(seq: int, m: Any) -> bool:
    """Whether ``m`` is item ``seq`` (an item out of sequence is dropped)."""
    return m.get_type() != "MISSION_ACK" and m.seq == seq


def _same_frame(sent: int, got: int) -> bool:
    return INT_FRAME.get(sent, sent) == INT_FRAME.get(got, got)


def difference(sent: MissionItem, got: MissionItem) -> str | None:
    """How ``got`` (read back from a vehicle) differs from ``sent`` beyond what a vehicle may
    round (see the module's "What is compared"), or None."""
    if got.command != sent.command:
        return f"command {_name('MAV_CMD', sent.command)} came back as {got.command}"
    if sent.frame != FRAME_MISSION and not _same_frame(sent.frame, got.frame):
        return f"frame {sent.frame} came back as {got.frame}"
    if (got.x, got.y) != (sent.x, sent.y):
        return f"x, y {sent.x}, {sent.y} came back as {got.x}, {got.y}"
    if abs(got.z - _f32(sent.z)) > ALT_TOLERANCE:
        return f"z {sent.z:g} came back as {got.z:g}"
    for k in range(1, 5):
        a, b = getattr(sent, f"param{k}"), getattr(got, f"param{k}")
        if not math.isnan(a) and not abs(_f32(a) - b) <= 1e-6 * max(1.0, abs(a)):
            return f"param{k} {a:g} came back as {b:g}"
    if got.autocontinue != sent.autocontinue:
        return f"autocontinue {sent.autocontinue} came back as {got.autocontinue}"
    return None


def compare(sent: list[MissionItem], got: list[MissionItem], skip_home: bool = False) -> None:
    """Check the mission read back against the one sent, item for item ([`difference`][]);
    ``skip_home`` leaves item 0 out (an ArduPilot vehicle's own home).

    Raises
    ------
    MissionMismatchError
        At the first difference, naming the item.
    """
    if len(got) != len(sent):
        raise MissionMismatchError(
            f"the vehicle holds {len(got)} mission items after {len(sent)} were sent"
        )
    for seq, (a, b) in enumerate(zip(sent, got, strict=True)):
        if skip_home and seq == 0:
            continue
        if (why := difference(a, b)) is not None:
            raise MissionMismatchError(
                f"the vehicle's mission item {seq} ({_name('MAV_CMD', a.command)}) differs "
                f"from the one sent: {why}"
            )


def upload(
    mission: Mission,
    connection: str,
    *,
    timeout: float = TIMEOUT,
    retries: int = RETRIES,
    system: int | None = None,
) -> UploadReport:
    """Send ``mission`` to the vehicle on ``connection`` with the mission protocol, read it
    back and compare the two item for item (the module's docstring has the details).

    Parameters
    ----------
    mission
        The mission, from [`read_mission`][].
    connection
        One of `URL_FORMS`, e.g. ``udpin:0.0.0.0:14550``.
    timeout
        Seconds without an answer before a message is sent again (mission items wait at most
        `ITEM_TIMEOUT`); the vehicle's heartbeat is waited for ``(retries + 1) * timeout``.
    retries
        Most times a message is sent again.
    system
        The vehicle's system id; by default the first autopilot heard.

    Returns
    -------
    UploadReport
        The vehicle, the items sent and read back, the resends.

    Warns
    -----
    SpeedWarning
        A ``DO_CHANGE_SPEED`` beyond a multirotor's range (ArduCopter ``WPNAV_SPEED``).

    Raises
    ------
    OptionError
        A malformed connection, timeout or retries.
    VehicleTimeoutError
        No heartbeat, or no answer after the resends.
    VehicleRefusedError
        The vehicle ended the upload or download with an error ``MISSION_ACK``.
    VehicleError
        The connection cannot be opened or was closed, or the vehicle broke the protocol.
    MissionMismatchError
        The mission read back differs from the one sent.
    MissingExtraError
        pymavlink is not installed.
    """
    url = parse_connection(connection)
    if not (math.isfinite(timeout) and 0 < timeout <= 60):
        raise OptionError(f"--timeout: expected seconds in (0, 60], got {timeout:g}")
    if not 0 <= retries <= 20:
        raise OptionError(f"--retries: expected 0 to 20, got {retries}")
    if (fastest := mission.fastest()) is not None and fastest[0] > SPEED_MAX:
        warnings.warn(
            SpeedWarning(
                f"{mission.source.name} asks for {fastest[0]:g} m/s (item {fastest[1]}), beyond "
                f"ArduCopter's WPNAV_SPEED range ({SPEED_MAX:g} m/s)"
            ),
            stacklevel=2,
        )
    link = _Link(url, timeout, retries)
    try:
        link.connect((retries + 1) * timeout, system)
        assert link.target is not None
        sent = mission.for_autopilot(link.autopilot)
        link.send_mission(sent)
        got = link.download()
    finally:
        link.close()
    ardupilot = link.autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA
    report = UploadReport(
        url, *link.target, _autopilot(link.autopilot), sent, got, link.resends, ardupilot
    )
    compare(sent, got, skip_home=ardupilot)
    return report
