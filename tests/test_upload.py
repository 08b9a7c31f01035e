"""Missions sent over MAVLink (``swarmfield upload``) to a vehicle on loopback: ArduPilot and
PX4 SITL cannot be installed here, so the vehicle is `Vehicle`, the vehicle's side of the
mission protocol (mavlink.io/en/services/mission.html) written here with pymavlink, on a UDP
or TCP socket of 127.0.0.1 with a free port, in a thread.

Run by hand it is a vehicle to try the command against::

    python tests/test_upload.py udpin:127.0.0.1:14550 [--ardupilot]
    swarmfield upload RUN --uav 1 --connection udpout:127.0.0.1:14550
"""

from __future__ import annotations

import json
import math
import socket
import struct
import sys
import threading
import time
from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner

pytest.importorskip("pymap3d", reason="the missions extra (pymap3d) is not installed")
mavutil = pytest.importorskip("pymavlink.mavutil", reason="pymavlink is not installed")
from pymavlink import mavwp  # noqa: E402
from pymavlink.dialects.v20 import common as mavlink2  # noqa: E402

from swarmfield.cli import app  # noqa: E402
from swarmfield.errors import (  # noqa: E402
    MissingExtraError,
    MissionMismatchError,
    RunFolderError,
    VehicleRefusedError,
    VehicleTimeoutError,
)
from swarmfield.export.upload import find_mission, read_mission, upload  # noqa: E402

runner = CliRunner()
ORIGIN = "47.397742,8.545594,488"
PX4, ARDUPILOT = mavlink2.MAV_AUTOPILOT_PX4, mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA
#: Fields of a stored item, in MISSION_ITEM_INT's order after the sequence number.
FIELDS = ("frame", "command", "autocontinue", "param1", "param2", "param3", "param4", "x", "y", "z")


class Vehicle(threading.Thread):
    """A vehicle speaking MAVLink 2 on ``url`` (``udpin:127.0.0.1:0`` listens on a free
    port): a heartbeat every ``beat`` s once a ground station has spoken, and the vehicle's
    side of mission upload and download. The options make it misbehave:

    ``autopilot``: the heartbeat's; ArduPilot keeps its own home (``home``) as item 0.
    ``mute``: heartbeats, but no answer to anything. ``refuse``: answer ``MISSION_COUNT`` with
    this ``MAV_MISSION_RESULT``. ``refuse_item``: refuse that item as unsupported. ``lose``:
    ``(direction, type, seq)`` of messages lost once (``"in"`` on arrival, ``"out"`` on
    the way). ``legacy``: ask with ``MISSION_REQUEST``. ``alter``: change stored items.
    The vehicle leaves resends to the ground station; an item out of sequence is asked for
    again.
    """

    def __init__(
        self,
        url: str = "udpin:127.0.0.1:0",
        *,
        autopilot: int = PX4,
        home: tuple[int, int, float] = (473_000_000, 85_000_000, 500.0),
        mute: bool = False,
        refuse: int | None = None,
        refuse_item: int | None = None,
        lose: tuple[tuple[str, str, int | None], ...] = (),
        legacy: bool = False,
        alter: dict[str, float] | None = None,
        beat: float = 0.05,
    ) -> None:
        super().__init__(daemon=True)
        self.conn = mavutil.mavlink_connection(url, source_system=1, source_component=1)
        self.conn.mav = mavlink2.MAVLink(self.conn, srcSystem=1, srcComponent=1)
        self.conn.mav.robust_parsing = True
        self.conn.WIRE_PROTOCOL_VERSION, self.conn.first_byte = "2.0", False
        sock = getattr(self.conn, "listen", None) or self.conn.port
        self.port = sock.getsockname()[1]
        self.autopilot, self.home, self.mute, self.beat = autopilot, home, mute, beat
        self.refuse, self.refuse_item, self.legacy, self.alter = refuse, refuse_item, legacy, alter
        self.lose = set(lose)
        self.stored: list[dict[str, float]] = []
        self.incoming: list[dict[str, float]] | None = None
        self.heard: list[tuple[str, int | None]] = []
        self.acks: list[int] = []
        self.stop = threading.Event()

    def __enter__(self) -> Vehicle:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop.set()
        self.join(5)
        self.conn.close()

    def _lost(self, direction: str, kind: str, seq: int | None) -> bool:
        if (direction, kind, seq) in self.lose:
            self.lose.discard((direction, kind, seq))
            return True
        return False

    def _request(self, seq: int) -> None:
        kind = "MISSION_REQUEST" if self.legacy else "MISSION_REQUEST_INT"
        if not self._lost("out", kind, seq):
            send = (
                self.conn.mav.mission_request_send
                if self.legacy
                else (self.conn.mav.mission_request_int_send)
            )
            send(*self.gcs, seq)

    def run(self) -> None:
        next_beat = 0.0
        while not self.stop.is_set():
            if time.monotonic() >= next_beat:
                self.conn.mav.heartbeat_send(2, self.autopilot, 0, 0, 3)  # quadrotor, standby
                next_beat = time.monotonic() + self.beat
            m = self.conn.recv_match(blocking=True, timeout=0.01)
            if m is not None and m.get_type() != "BAD_DATA":
                self._handle(m)
        while (m := self.conn.recv_match()) is not None:  # what arrived before the stop
            if m.get_type() != "BAD_DATA":
                self._handle(m)

    def _handle(self, m: Any) -> None:
        kind, seq = m.get_type(), getattr(m, "seq", None)
        self.heard.append((kind, seq))
        if kind == "HEARTBEAT" or self._lost("in", kind, seq) or self.mute:
            return
        self.gcs = (m.get_srcSystem(), m.get_srcComponent())
        mav = self.conn.mav
        if kind == "MISSION_COUNT":
            if self.refuse is not None:
                mav.mission_ack_send(*self.gcs, self.refuse)
                return
            self.incoming, self.expected = [], m.count
            if m.count == 0:
                self._commit()
            else:
                self._request(0)
        elif kind == "MISSION_ITEM_INT" and self.incoming is not None:
            if m.seq != len(self.incoming):
                self._request(len(self.incoming))  # out of sequence: dropped, asked again
            elif m.seq == self.refuse_item:
                self.incoming = None
                mav.mission_ack_send(*self.gcs, mavlink2.MAV_MISSION_UNSUPPORTED)
            else:
                self.incoming.append({f: getattr(m, f) for f in FIELDS})
                if len(self.incoming) == self.expected:
                    self._commit()
                else:
                    self._request(len(self.incoming))
        elif kind == "MISSION_REQUEST_LIST":
            mav.mission_count_send(*self.gcs, len(self.stored))
        elif kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST") and seq < len(self.stored):
            item = {**self.stored[seq], **(self.alter or {})}
            mav.mission_item_int_send(
                *self.gcs, seq, *(item[f] for f in FIELDS[:2]), 0, *(item[f] for f in FIELDS[2:])
            )
        elif kind == "MISSION_ACK":
            self.acks.append(m.type)

    def _commit(self) -> None:
        assert self.incoming is not None
        self.stored, self.incoming = self.incoming, None
        if self.autopilot == ARDUPILOT and self.stored:
            lat, lon, alt = self.home
            self.stored[0] = {**self.stored[0], "x": lat, "y": lon, "z": alt}
        self.conn.mav.mission_ack_send(*self.gcs, mavlink2.MAV_MISSION_ACCEPTED)


def _f32(x: float) -> float:
    return struct.unpack("<f", struct.pack("<f", x))[0]


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """A short run exported in both formats (metre-scale example, so no speed warning)."""
    folder = tmp_path_factory.mktemp("upload") / "run"
    scenario = Path(__file__).parent.parent / "scenarios" / "example-open.yaml"
    res = runner.invoke(
        app, ["run", str(scenario), "--out", str(folder), "-q", "--set", "sim.t_max=3"]
    )
    assert res.exit_code in (0, 1), res.output
    for fmt in ("qgc-plan", "qgc-wpl"):
        args = ["--origin", ORIGIN, "--format", fmt, "--spacing", "0.5"]
        res = runner.invoke(app, ["export", str(folder), *args])
        assert res.exit_code == 0 and "warning" not in res.output, res.output
    return folder


def _exported(path: Path) -> list[dict[str, float]]:
    """The items of an exported file as a vehicle should hold them, read with the file
    format's own tools (pymavlink's loader, JSON), not with swarmfield's reader."""
    out = []
    if path.suffix == ".waypoints":
        loader = mavwp.MAVWPLoader()
        loader.load(str(path))
        rows = [loader.wp(k) for k in range(1, loader.count())]
        raw = [tuple(getattr(w, f) for f in FIELDS) for w in rows]
    else:
        items = json.loads(path.read_text())["mission"]["items"]
        raw = [
            (
                i["frame"],
                i["command"],
                int(i["autoContinue"]),
                *(math.nan if p is None else p for p in i["params"]),
            )
            for i in items
        ]
    for frame, command, auto, *params, x, y, z in raw:
        scale = 1e7 if frame in (0, 3) else 1  # degrees in the files, 1e-7 degrees on the wire
        values = [{0: 5, 3: 6}.get(frame, frame), command, auto, *map(_f32, params)]
        values += [round(x * scale), round(y * scale), _f32(z)]
        out.append(dict(zip(FIELDS, values, strict=True)))
    return out


def _same(a: dict[str, float], b: dict[str, float]) -> bool:
    return all(a[k] == b[k] or (math.isnan(a[k]) and math.isnan(b[k])) for k in FIELDS)


@pytest.mark.parametrize("fmt", ["qgc-plan", "qgc-wpl"])
def test_an_uploaded_mission_is_received_item_for_item_as_exported(run_dir, fmt):
    path = run_dir / f"missions-{fmt}" / "uav-2.plan"
    path = path if fmt == "qgc-plan" else path.with_name("uav-2.waypoints")
    with Vehicle() as vehicle:
        url = f"udpout:127.0.0.1:{vehicle.port}"
        res = runner.invoke(
            app, ["upload", str(run_dir / f"missions-{fmt}"), "--uav", "2", "--connection", url]
        )
    assert res.exit_code == 0, res.output
    expected = _exported(path)
    assert len(vehicle.stored) == len(expected) > 10
    assert all(_same(a, b) for a, b in zip(vehicle.stored, expected, strict=True))
    assert {i["command"] for i in vehicle.stored} == {16, 22, 178}
    assert vehicle.acks == [mavlink2.MAV_MISSION_ACCEPTED]  # the download's end
    assert ("HEARTBEAT", None) == vehicle.heard[0]  # the ground station spoke first
    assert f"read back {len(expected)} items, as sent" in res.output
    assert "vehicle 1 (PX4)" in res.output


def test_an_ardupilot_vehicle_gets_the_home_first_and_keeps_its_own(run_dir):
    path = run_dir / "missions-qgc-wpl" / "uav-1.waypoints"
    with Vehicle("tcpin:127.0.0.1:0", autopilot=ARDUPILOT) as vehicle:
        report = upload(read_mission(path), f"tcp:127.0.0.1:{vehicle.port}")
    assert report.home_is_vehicles and report.resends == 0
    assert (vehicle.stored[0]["x"], vehicle.stored[0]["y"]) == vehicle.home[:2]
    home = mavwp.MAVWPLoader()
    home.load(str(path))
    assert len(vehicle.stored) == home.count()  # the file's line 0 is the home too
    assert all(_same(a, b) for a, b in zip(vehicle.stored[1:], _exported(path), strict=True))


@pytest.mark.parametrize("legacy", [False, True])
def test_lost_messages_are_sent_again(run_dir, legacy):
    """The first MISSION_COUNT, the vehicle's request for item 3 and the ground station's
    request for item 2 of the read-back are lost: each is sent again after its timeout."""
    request = "MISSION_REQUEST" if legacy else "MISSION_REQUEST_INT"
    lose = (("in", "MISSION_COUNT", None), ("out", request, 3), ("in", "MISSION_REQUEST_INT", 2))
    mission = read_mission(find_mission(run_dir / "missions-qgc-plan", 3))
    with Vehicle(lose=lose, legacy=legacy) as vehicle:
        start = time.monotonic()
        report = upload(mission, f"udpout:127.0.0.1:{vehicle.port}", timeout=0.2)
    assert report.resends == 3 and time.monotonic() - start < 3
    assert vehicle.heard.count(("MISSION_COUNT", None)) == 2
    assert vehicle.heard.count(("MISSION_ITEM_INT", 2)) == 2  # resent: no request came
    assert vehicle.heard.count(("MISSION_REQUEST_INT", 2)) == 2
    assert len(report.received) == len(mission.items) and not vehicle.lose


def test_a_vehicle_that_never_answers_is_one_line_and_exit_2(run_dir):
    nobody = f"udpout:127.0.0.1:{_free_port()}"
    base = ["upload", str(run_dir / "missions-qgc-plan"), "--uav", "1", "--timeout", "0.05"]
    start = time.monotonic()
    res = runner.invoke(app, [*base, "--retries", "2", "--connection", nobody])
    assert res.exit_code == 2 and "no heartbeat from a vehicle" in res.output
    assert len(res.output.strip().splitlines()) == 1 and time.monotonic() - start < 2
    with Vehicle(mute=True) as vehicle:
        url = f"udpout:127.0.0.1:{vehicle.port}"
        res = runner.invoke(app, [*base, "--connection", url])
    assert res.exit_code == 2 and len(res.output.strip().splitlines()) == 1
    assert "vehicle 1 did not answer MISSION_COUNT" in res.output and "sent 6 times" in res.output
    assert vehicle.heard.count(("MISSION_COUNT", None)) == 6
    with pytest.raises(VehicleTimeoutError), Vehicle(mute=True) as vehicle:
        upload(
            read_mission(find_mission(run_dir / "missions-qgc-wpl", 1)),
            f"udpout:127.0.0.1:{vehicle.port}",
            timeout=0.02,
            retries=1,
        )


def test_a_vehicle_that_refuses_is_one_line_and_exit_2(run_dir):
    with Vehicle(refuse=mavlink2.MAV_MISSION_NO_SPACE) as vehicle:
        url = f"udpout:127.0.0.1:{vehicle.port}"
        res = runner.invoke(
            app, ["upload", str(run_dir / "missions-qgc-plan"), "--uav", "1", "--connection", url]
        )
    assert res.exit_code == 2 and len(res.output.strip().splitlines()) == 1
    assert "refused the mission on MISSION_COUNT: MAV_MISSION_NO_SPACE" in res.output
    mission = read_mission(find_mission(run_dir / "missions-qgc-plan", 1))
    with pytest.raises(VehicleRefusedError, match="MISSION_ITEM_INT 2: MAV_MISSION_UNSUPPORTED"):
        with Vehicle(refuse_item=2) as vehicle:
            upload(mission, f"udpout:127.0.0.1:{vehicle.port}")


def test_a_vehicle_holding_another_mission_is_caught(run_dir):
    mission = read_mission(find_mission(run_dir / "missions-qgc-plan", 1))
    with pytest.raises(MissionMismatchError, match=r"item 0 \(MAV_CMD_NAV_TAKEOFF\).*z 10"):
        with Vehicle(alter={"z": 12.0}) as vehicle:
            upload(mission, f"udpout:127.0.0.1:{vehicle.port}")


def test_wrong_input_is_one_line_and_exit_2(run_dir, tmp_path):
    url = f"udpout:127.0.0.1:{_free_port()}"
    fresh = tmp_path / "fresh"
    fresh.mkdir()
    cases = [
        ([str(run_dir), "--uav", "1", "--connection", "14550"], "--connection: expected udpin"),
        ([str(run_dir), "--uav", "1", "--connection", "serial:/dev/ttyUSB0"], "--connection"),
        ([str(run_dir), "--uav", "1", "--connection", "udpout:127.0.0.1:70000"], "--connection"),
        ([str(run_dir), "--uav", "9", "--connection", url], "--uav: UAV 9 has no mission"),
        ([str(run_dir), "--uav", "0", "--connection", url], "--uav"),
        ([str(run_dir), "--uav", "1", "--connection", url], "in both missions-qgc-plan/"),
        ([str(fresh), "--uav", "1", "--connection", url], "no exported mission"),
        ([str(tmp_path / "nowhere"), "--uav", "1", "--connection", url], "no such folder"),
        (
            [
                str(run_dir / "missions-qgc-wpl"),
                "--uav",
                "1",
                "--connection",
                "udpout:no-such-host.invalid:1",
            ],
            "unknown host",
        ),
    ]
    for args, problem in cases:
        res = runner.invoke(app, ["upload", *args])
        assert res.exit_code == 2, (args, res.output)
        assert problem in res.output and len(res.output.strip().splitlines()) == 1, res.output
    assert "UAVs 1-5 do" in runner.invoke(app, ["upload", *cases[3][0]]).output


def test_damaged_files_are_refused_naming_the_place(run_dir, tmp_path):
    good = (run_dir / "missions-qgc-wpl" / "uav-1.waypoints").read_text().splitlines()
    (tmp_path / "uav-1.waypoints").write_text("\n".join([*good[:3], "3\t0\t3\t16", *good[4:]]))
    with pytest.raises(RunFolderError, match=r"uav-1\.waypoints:4: not a mission item"):
        read_mission(tmp_path / "uav-1.waypoints")
    plan = json.loads((run_dir / "missions-qgc-plan" / "uav-1.plan").read_text())
    plan["mission"]["items"][1] = {"type": "ComplexItem", "complexItemType": "survey"}
    (tmp_path / "uav-1.plan").write_text(json.dumps(plan))
    with pytest.raises(RunFolderError, match="item 2 is a 'ComplexItem'; only SimpleItems"):
        read_mission(tmp_path / "uav-1.plan")


def test_a_fast_mission_warns_on_one_line_and_is_still_sent(run_dir, tmp_path):
    folder = tmp_path / "fast"
    folder.mkdir()
    lines = (run_dir / "missions-qgc-wpl" / "uav-1.waypoints").read_text().splitlines()
    k = next(i for i, line in enumerate(lines) if line.split("\t")[3:4] == ["178"])
    fields = lines[k].split("\t")
    lines[k] = "\t".join([*fields[:5], "72", *fields[6:]])
    (folder / "uav-1.waypoints").write_text("\n".join(lines) + "\n")
    with Vehicle() as vehicle:
        url = f"udpout:127.0.0.1:{vehicle.port}"
        res = runner.invoke(app, ["upload", str(folder), "--uav", "1", "--connection", url])
    assert res.exit_code == 0, res.output
    warned = [line for line in res.output.splitlines() if line.startswith("warning:")]
    assert len(warned) == 1 and "72 m/s" in warned[0] and "WPNAV_SPEED" in warned[0]
    assert any(i["param2"] == 72 for i in vehicle.stored)


def test_missing_pymavlink_names_the_extra(run_dir, monkeypatch):
    monkeypatch.setitem(sys.modules, "pymavlink", None)
    res = runner.invoke(
        app,
        [
            "upload",
            str(run_dir / "missions-qgc-plan"),
            "--uav",
            "1",
            "--connection",
            "udpin:127.0.0.1:14550",
        ],
    )
    assert res.exit_code == 2 and "needs pymavlink" in res.output and "[missions]" in res.output
    with pytest.raises(MissingExtraError):
        upload(read_mission(find_mission(run_dir / "missions-qgc-plan", 1)), "udpin:0.0.0.0:1")


if __name__ == "__main__":  # a vehicle to try the command against, until Ctrl-C
    url = sys.argv[1] if len(sys.argv) > 1 else "udpin:127.0.0.1:14550"
    autopilot = ARDUPILOT if "--ardupilot" in sys.argv else PX4
    with Vehicle(url, autopilot=autopilot, beat=1.0) as vehicle:
        print(f"vehicle 1 on {url} (port {vehicle.port}); Ctrl-C to stop", flush=True)
        held = vehicle.stored
        try:
            while True:
                time.sleep(0.2)
                if vehicle.stored is not held:
                    held = vehicle.stored
                    print(f"holds a mission of {len(held)} items", flush=True)
        except KeyboardInterrupt:
            pass
