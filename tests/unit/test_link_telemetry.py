"""The registry's telemetry for the operator: ground speed, GPS fix and satellites, home and the distance to
it, and every STATUSTEXT with its vehicle and severity (chunks joined). Sans-IO: encoded frames and `now`."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from vehicles.geo import to_latlon
from vehicles.link.codec import Decoder, Encoder
from vehicles.link.registry import TEXTS_KEPT, Registry

LAT, LON = 43.565, 1.474


class Vehicle:
    """One vehicle's encoder feeding a registry through a decoder, as the link does."""

    def __init__(self, reg: Registry, sysid: int = 1, compid: int = 1) -> None:
        self.reg, self.enc, self.dec = reg, Encoder(sysid=sysid, compid=compid), Decoder()

    def send(self, msg, now: float) -> list:
        return [ev for m in self.dec.feed(self.enc.encode(msg)) for ev in self.reg.receive(m, now)]

    def heartbeat(self, now: float = 0.0, mav_type: int = mavlink.MAV_TYPE_QUADROTOR) -> None:
        self.send(
            mavlink.MAVLink_heartbeat_message(
                mav_type, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 0, 4, 3
            ),
            now,
        )

    def position(
        self,
        east: float | None,
        north: float | None,
        now: float,
        *,
        rel: float = 20.0,
        vx: int = 0,
        vy: int = 0,
        vz: int = 0,
    ) -> None:
        """GLOBAL_POSITION_INT at metres east, north of LAT, LON (None, None: ArduPilot's 0, 0 without a fix)."""
        lat, lon = (0.0, 0.0) if east is None or north is None else to_latlon(LAT, LON, east, north)
        self.send(
            mavlink.MAVLink_global_position_int_message(
                0, round(lat * 1e7), round(lon * 1e7), 150_000 + round(rel * 1000), round(rel * 1000), vx, vy, vz, 9000
            ),
            now,
        )


def test_ground_speed_climb_and_altitude_come_from_global_position_int():
    reg = Registry()
    v = Vehicle(reg)
    v.heartbeat()
    v.position(0, 0, 1.0, rel=12.5, vx=300, vy=-400, vz=-150)  # cm/s north, east, down
    s = reg.get(1)
    assert s.ground_speed == pytest.approx(5.0) and s.position.climb == pytest.approx(1.5)
    assert s.position.relative_alt == 12.5 and s.position.heading == 90.0


def test_gps_fix_and_satellites_from_gps_raw_int_with_unknowns_as_none():
    reg = Registry()
    v = Vehicle(reg)
    v.heartbeat()
    assert reg.get(1).gps is None
    v.send(mavlink.MAVLink_gps_raw_int_message(0, mavlink.GPS_FIX_TYPE_3D_FIX, 0, 0, 0, 121, 200, 0, 0, 10), 1.0)
    gps = reg.get(1).gps
    assert (gps.fix_type, gps.fix_name, gps.satellites, gps.hdop, gps.time) == (3, "3D", 10, 1.21, 1.0)
    v.send(
        mavlink.MAVLink_gps_raw_int_message(0, mavlink.GPS_FIX_TYPE_RTK_FIXED, 0, 0, 0, 65535, 65535, 0, 0, 255), 2.0
    )
    gps = reg.get(1).gps
    assert (gps.fix_name, gps.satellites, gps.hdop) == ("RTK fixed", None, None)
    v.send(mavlink.MAVLink_gps_raw_int_message(0, mavlink.GPS_FIX_TYPE_NO_FIX, 0, 0, 0, 0, 0, 0, 0, 0), 3.0)
    assert reg.get(1).gps.fix_name == "no fix"


def test_distance_to_home_from_home_position_else_the_first_real_position():
    reg = Registry()
    v = Vehicle(reg)
    v.heartbeat()
    assert reg.get(1).home_distance is None  # nothing heard yet
    v.position(None, None, 0.5)  # ArduPilot's 0, 0 before its position estimate: not a position
    assert reg.get(1).first_fix is None and reg.get(1).home_distance is None
    v.position(10, 0, 1.0)
    v.position(40, 40, 2.0)
    s = reg.get(1)
    assert s.home is None and s.home_distance == pytest.approx(math.hypot(30, 40), abs=0.05)  # from the first fix
    hlat, hlon = to_latlon(LAT, LON, 40, 10)
    v.send(
        mavlink.MAVLink_home_position_message(
            round(hlat * 1e7), round(hlon * 1e7), 150_000, 0, 0, 0, [1, 0, 0, 0], 0, 0, 0, 0
        ),
        3.0,
    )
    s = reg.get(1)
    assert s.home.alt == 150.0 and s.home_distance == pytest.approx(30.0, abs=0.05)  # home said wins
    v.position(None, None, 4.0)  # the estimate lost: no distance rather than one from (0, 0)
    assert reg.get(1).home_distance is None


def test_every_statustext_is_kept_with_its_vehicle_component_and_severity():
    reg = Registry()
    a, b, camera, stranger = Vehicle(reg, 1), Vehicle(reg, 2), Vehicle(reg, 1, 100), Vehicle(reg, 9)
    a.heartbeat()
    b.heartbeat(mav_type=mavlink.MAV_TYPE_GROUND_ROVER)
    stranger.send(mavlink.MAVLink_statustext_message(mavlink.MAV_SEVERITY_INFO, b"who am I", 0, 0), 0.5)
    assert (
        a.send(
            mavlink.MAVLink_statustext_message(mavlink.MAV_SEVERITY_CRITICAL, b"PreArm: Need Position Estimate", 0, 0),
            1.0,
        )
        == []
    )
    b.send(mavlink.MAVLink_statustext_message(mavlink.MAV_SEVERITY_INFO, b"Reached command #3", 0, 0), 1.5)
    camera.send(mavlink.MAVLink_statustext_message(mavlink.MAV_SEVERITY_WARNING, b"camera: storage full", 0, 0), 2.0)
    a.send(mavlink.MAVLink_statustext_message(mavlink.MAV_SEVERITY_NOTICE, b"Mission Complete", 0, 0), 3.0)
    texts = reg.texts()
    assert [(t.number, t.sysid, t.compid, t.severity_name, t.text) for t in texts] == [
        (0, 1, 1, "CRITICAL", "PreArm: Need Position Estimate"),
        (1, 2, 1, "INFO", "Reached command #3"),
        (2, 1, 100, "WARNING", "camera: storage full"),
        (3, 1, 1, "NOTICE", "Mission Complete"),
    ]
    assert [t.number for t in reg.texts(since=2)] == [2, 3] and reg.texts_heard == 4
    assert texts[0].time == 1.0


def test_a_chunked_statustext_is_joined_and_a_lost_last_chunk_does_not_hold_it_for_ever():
    reg = Registry()
    a = Vehicle(reg)
    a.heartbeat()
    long = "PreArm: " + "x" * 60 + " end"  # 72 characters: two chunks
    a.send(mavlink.MAVLink_statustext_message(mavlink.MAV_SEVERITY_CRITICAL, long[:50].encode(), 7, 0), 1.0)
    assert reg.texts() == ()  # waits for the rest
    a.send(mavlink.MAVLink_statustext_message(mavlink.MAV_SEVERITY_CRITICAL, long[50:].encode(), 7, 1), 1.1)
    (t,) = reg.texts()
    assert t.text == long and t.time == 1.0
    a.send(mavlink.MAVLink_statustext_message(mavlink.MAV_SEVERITY_ERROR, b"y" * 50, 8, 0), 2.0)  # its end is lost
    a.send(mavlink.MAVLink_statustext_message(mavlink.MAV_SEVERITY_INFO, b"later", 0, 0), 5.0)
    assert [x.text for x in reg.texts(since=1)] == ["y" * 50, "later"]


def test_the_registry_keeps_the_last_texts_only_and_numbers_on():
    reg = Registry()
    a = Vehicle(reg)
    a.heartbeat()
    for i in range(TEXTS_KEPT + 5):
        a.send(mavlink.MAVLink_statustext_message(mavlink.MAV_SEVERITY_INFO, f"t{i}".encode(), 0, 0), float(i))
    texts = reg.texts()
    assert len(texts) == TEXTS_KEPT and texts[0].number == 5 and texts[-1].text == f"t{TEXTS_KEPT + 4}"
    assert reg.texts(since=reg.texts_heard) == ()
