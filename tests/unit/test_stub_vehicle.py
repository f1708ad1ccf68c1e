"""A stub vehicle without sockets: commands, modes, mission execution and faults as
ArduPilot 4.7 behaves (measured on SITL), driven with messages through real bytes and a fake clock."""

from __future__ import annotations

import itertools

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_stub import faults as F
from sitl_stub.kinematics import Position, horizontal_distance, offset
from sitl_stub.vehicle import COPTER_MODES, ROVER_MODES, SimVehicle, VehicleSpec, payload_map
from tests.unit.test_stub_mission_protocol import wire

M = mavlink
LAT, LON = 43.5650, 1.4740


class Harness:
    """Feeds a SimVehicle messages and simulated time; keeps what it sent, with compids."""

    def __init__(self, kind: str = "copter", *, ready_after: float = 0.0, boot_time: float = 0.0, **spec) -> None:
        self.v = SimVehicle(
            VehicleSpec(kind=kind, sysid=1, lat=LAT, lon=LON, alt=100.0, **spec),
            ready_after=ready_after,
            boot_time=boot_time,
        )
        self.now = 0.0
        self.out: list[tuple[int, mavlink.MAVLink_message]] = []

    def send(self, msg) -> list:
        got = self.v.handle(wire(msg), self.now)
        self.out += got
        return got

    def cmd(self, command: int, *p: float, comp: int = 1) -> int:
        params = [*p, *[0.0] * (7 - len(p))]
        got = self.send(M.MAVLink_command_long_message(1, comp, command, 0, *params))
        acks = [m for _, m in got if m.get_type() == "COMMAND_ACK"]
        assert len(acks) == 1 and acks[0].command == command
        return acks[0].result

    def run(self, seconds: float, until=None, step: float = 0.5) -> None:
        t = 0.0
        while t < seconds - 1e-9:
            self.now += 0.02
            self.out += self.v.advance(step, self.now)
            t += step
            if until is not None and until(self.v):
                return

    def ask(self, *kinds: str, hz: float = 4.0) -> None:
        for kind in kinds:
            assert (
                self.cmd(M.MAV_CMD_SET_MESSAGE_INTERVAL, getattr(M, f"MAVLINK_MSG_ID_{kind}"), 1e6 / hz)
                == M.MAV_RESULT_ACCEPTED
            )

    def msgs(self, kind: str, compid: int | None = None) -> list:
        return [m for c, m in self.out if m.get_type() == kind and (compid is None or c == compid)]

    def texts(self) -> list[str]:
        return [m.text for m in self.msgs("STATUSTEXT")]

    def upload(self, items: list[tuple]) -> None:
        """Upload (command, x_m_east, y_m_north, z, p1..p4) tuples after a home item.

        east None: no position (x = y = 0); east "shoot": DIGICAM_CONTROL's x = 1.
        """
        msgs = [M.MAVLink_mission_item_int_message(1, 1, 0, 0, 16, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0)]
        for i, (cmd, east, north, z, *p) in enumerate(items, start=1):
            p = [*p, 0.0, 0.0, 0.0, 0.0][:4]
            if east is None:
                x = y = 0
            elif east == "shoot":
                x, y = 1, 0
            else:
                lat, lon = offset(LAT, LON, east, north)
                x, y = round(lat * 1e7), round(lon * 1e7)
            msgs.append(
                M.MAVLink_mission_item_int_message(
                    1, 1, i, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, cmd, 0, 1, *p, x, y, z, 0
                )
            )
        self.send(M.MAVLink_mission_count_message(1, 1, len(msgs), 0))
        for m in msgs:
            self.send(m)
        assert self.msgs("MISSION_ACK")[-1].type == M.MAV_MISSION_ACCEPTED


def at(h: Harness, east: float, north: float) -> float:
    lat, lon = offset(LAT, LON, east, north)
    return horizontal_distance(h.v.pos, Position(lat=lat, lon=lon))


def start(h: Harness) -> None:
    assert h.cmd(M.MAV_CMD_DO_SET_MODE, 1, h.v.parts.modes.modes["GUIDED"]) == M.MAV_RESULT_ACCEPTED
    assert h.cmd(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    assert h.cmd(M.MAV_CMD_MISSION_START) == M.MAV_RESULT_ACCEPTED


def test_heartbeat_identifies_an_ardupilot_copter_and_rover():
    for kind, mav_type in (("copter", M.MAV_TYPE_QUADROTOR), ("rover", M.MAV_TYPE_GROUND_ROVER)):
        h = Harness(kind)
        h.run(1.0)
        hb = h.msgs("HEARTBEAT", 1)[0]
        assert (hb.type, hb.autopilot) == (mav_type, M.MAV_AUTOPILOT_ARDUPILOTMEGA)
        assert hb.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert (COPTER_MODES["AUTO"], COPTER_MODES["BRAKE"], ROVER_MODES["AUTO"], ROVER_MODES["GUIDED"]) == (3, 17, 10, 15)


def test_set_mode_is_not_acked_but_shows_in_the_next_heartbeat():
    h = Harness()
    got = h.send(M.MAVLink_set_mode_message(1, 1, COPTER_MODES["LOITER"]))
    assert [m for _, m in got if m.get_type() == "COMMAND_ACK"] == []
    h.run(1.0)
    assert h.msgs("HEARTBEAT", 1)[-1].custom_mode == COPTER_MODES["LOITER"]


def test_every_command_is_acked_even_unknown_ones():
    h = Harness()
    assert h.cmd(31000) == M.MAV_RESULT_UNSUPPORTED
    assert h.cmd(M.MAV_CMD_DO_SET_MODE, 1, 99) == M.MAV_RESULT_FAILED
    assert h.cmd(M.MAV_CMD_REQUEST_MESSAGE, 9999) == M.MAV_RESULT_UNSUPPORTED


def test_arming_is_refused_with_a_reason_until_ready():
    h = Harness(ready_after=5.0)
    h.cmd(M.MAV_CMD_DO_SET_MODE, 1, COPTER_MODES["GUIDED"])
    assert h.cmd(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_FAILED
    assert h.texts()[-1] == "Arm: Need Position Estimate"
    h.run(5.0)
    assert h.cmd(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED and h.v.armed
    assert h.texts()[-1] == "Arming motors"


def test_autopilot_version_advertises_mission_int():
    h = Harness()
    for cmd, p in (
        (M.MAV_CMD_REQUEST_MESSAGE, (M.MAVLINK_MSG_ID_AUTOPILOT_VERSION,)),
        (M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, (1,)),
    ):
        assert h.cmd(cmd, *p) == M.MAV_RESULT_ACCEPTED
    versions = h.msgs("AUTOPILOT_VERSION")
    assert len(versions) == 2 and versions[0].capabilities & M.MAV_PROTOCOL_CAPABILITY_MISSION_INT


def test_copter_flies_takeoff_waypoint_land_and_reports_progress():
    h = Harness()
    h.upload(
        [
            (M.MAV_CMD_NAV_TAKEOFF, None, None, 20.0),
            (M.MAV_CMD_NAV_WAYPOINT, 100.0, 0.0, 20.0),
            (M.MAV_CMD_NAV_LAND, None, None, 0.0),
        ]
    )
    h.ask("MISSION_CURRENT", hz=1.0)
    h.run(1.0)
    cur = h.msgs("MISSION_CURRENT")[-1]
    assert cur.total == 3 and cur.mission_state == M.MISSION_STATE_NOT_STARTED  # total excludes home
    start(h)
    h.run(120.0, until=lambda v: not v.armed)
    # the takeoff and the waypoint report reaching; the final landing does not: the copter
    # disarms and rewinds its mission (measured on 4.7 SITL)
    assert [m.seq for m in h.msgs("MISSION_ITEM_REACHED")] == [1, 2]
    assert "Reached command #2" in h.texts() and "Reached command #1" not in h.texts()
    assert h.texts()[-2:] == ["Disarming motors", "Mission: 1 Takeoff"]
    assert not h.v.armed and h.v.parts.body.landed and at(h, 100.0, 0.0) < 0.5
    h.run(1.0)
    cur = h.msgs("MISSION_CURRENT")[-1]
    assert (cur.seq, cur.mission_state, h.v.mode) == (1, M.MISSION_STATE_ACTIVE, COPTER_MODES["AUTO"])
    # 100 m at 10 m/s plus 20 m up at 2.5 m/s and down at 1 m/s: about 38 simulated seconds
    assert 30.0 <= h.v.parts.clock.sim_t <= 45.0


def test_copter_on_ground_refuses_auto_without_takeoff_first():
    h = Harness()
    h.upload([(M.MAV_CMD_NAV_WAYPOINT, 50.0, 0.0, 20.0)])
    h.cmd(M.MAV_CMD_DO_SET_MODE, 1, COPTER_MODES["GUIDED"])
    h.cmd(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert h.cmd(M.MAV_CMD_MISSION_START) == M.MAV_RESULT_FAILED
    assert "Auto: Missing Takeoff Cmd" in h.texts()


def test_rover_skips_takeoff_and_land_and_stays_armed_in_auto_at_the_end():
    h = Harness("rover")
    h.upload(
        [
            (M.MAV_CMD_NAV_TAKEOFF, None, None, 10.0),
            (M.MAV_CMD_NAV_WAYPOINT, 0.0, 40.0, 0.0),
            (M.MAV_CMD_NAV_LAND, None, None, 0.0),
        ]
    )
    h.ask("MISSION_CURRENT", hz=1.0)
    start(h)
    h.run(60.0, until=lambda v: v.complete)
    h.run(1.0)
    # takeoff and land are started and dropped at once, without a word but ArduPilot's "Mission: N"
    assert {"Mission: 1 Takeoff", "Mission: 3 Land"} <= set(h.texts())
    assert not any(t.startswith("Skipping") for t in h.texts())
    assert [m.seq for m in h.msgs("MISSION_ITEM_REACHED")] == [2]
    assert h.texts()[-3:] == ["Reached waypoint #2", "Mission: 3 Land", "Mission Complete"]
    assert h.msgs("MISSION_CURRENT")[-1].mission_state == M.MISSION_STATE_COMPLETE
    assert h.v.mode == ROVER_MODES["AUTO"] and h.v.armed and at(h, 0.0, 40.0) < 0.5 and h.v.pos.alt == 0.0


def test_loiter_unlimited_holds_until_set_current_moves_it_on():
    h = Harness("rover")
    h.upload(
        [
            (M.MAV_CMD_NAV_WAYPOINT, 10.0, 0.0, 0.0),
            (M.MAV_CMD_NAV_LOITER_UNLIM, 20.0, 0.0, 0.0),
            (M.MAV_CMD_NAV_WAYPOINT, 30.0, 0.0, 0.0),
        ]
    )
    start(h)
    h.run(60.0)
    assert h.v.current_seq == 2 and at(h, 20.0, 0.0) < 0.5 and not h.v.complete
    h.send(M.MAVLink_mission_set_current_message(1, 1, 3))
    assert h.msgs("MISSION_CURRENT")[-1].seq == 3  # confirmed by MISSION_CURRENT
    h.run(30.0, until=lambda v: v.complete)
    assert h.v.complete and at(h, 30.0, 0.0) < 0.5


def test_do_set_mission_current_command_is_acked_and_confirmed():
    h = Harness("rover")
    h.upload([(M.MAV_CMD_NAV_WAYPOINT, 10.0, 0.0, 0.0), (M.MAV_CMD_NAV_WAYPOINT, 20.0, 0.0, 0.0)])
    assert h.cmd(M.MAV_CMD_DO_SET_MISSION_CURRENT, 2) == M.MAV_RESULT_ACCEPTED
    assert h.msgs("MISSION_CURRENT")[-1].seq == 2
    assert h.cmd(M.MAV_CMD_DO_SET_MISSION_CURRENT, 7) == M.MAV_RESULT_DENIED


def test_do_jump_change_speed_delays_relay_and_camera():
    h = Harness("rover", services=("cam_ir", "marker"))
    h.upload(
        [
            (M.MAV_CMD_DO_CHANGE_SPEED, None, None, 0.0, 1.0, 2.0),  # 1: 2 m/s
            (M.MAV_CMD_NAV_WAYPOINT, 10.0, 0.0, 0.0),  # 2
            (M.MAV_CMD_DO_DIGICAM_CONTROL, "shoot", None, 0.0),  # 3: on reaching 2
            (M.MAV_CMD_NAV_DELAY, None, None, 0.0, 5.0),  # 4: wait 5 s
            (M.MAV_CMD_CONDITION_DELAY, None, None, 0.0, 3.0),  # 5: delays the relay below
            (M.MAV_CMD_DO_SET_RELAY, None, None, 0.0, 0.0, 1.0),  # 6
            (M.MAV_CMD_NAV_WAYPOINT, 0.0, 0.0, 0.0),  # 7
            (M.MAV_CMD_DO_JUMP, None, None, 0.0, 2.0, 1.0),  # 8: back to 2, once
        ]
    )
    start(h)
    h.run(200.0, until=lambda v: v.complete)
    assert h.v.parts.body.speed == 2.0
    reached = [m.seq for m in h.msgs("MISSION_ITEM_REACHED")]
    # the vehicle verifies DO_CHANGE_SPEED and CONDITION_DELAY itself (so they report reaching);
    # the camera and the relay are AP_Mission's own and do not
    assert reached == [1, 2, 4, 5, 7, 2, 4, 5, 7]
    caps = h.msgs("CAMERA_IMAGE_CAPTURED", compid=M.MAV_COMP_ID_CAMERA)
    assert len(caps) == 2 and caps[0].capture_result == 1 and h.v.parts.payloads.images == 2
    assert h.v.parts.relays == {0: True}
    assert h.texts().count("Delaying 5 sec") == 2 and "speed: 2.0 m/s" in h.texts()
    # 4 legs of 10 m at 2 m/s, twice 5 s of NAV_DELAY
    assert 28.0 <= h.v.parts.clock.sim_t <= 35.0


def test_do_commands_after_a_waypoint_run_once_it_is_reached():
    h = Harness("rover", services=("cam_ir",))
    h.upload(
        [
            (M.MAV_CMD_NAV_WAYPOINT, 0.0, 40.0, 0.0),
            (M.MAV_CMD_DO_DIGICAM_CONTROL, "shoot", None, 0.0),
            (M.MAV_CMD_NAV_WAYPOINT, 0.0, 80.0, 0.0),
        ]
    )
    start(h)
    h.run(9.5, step=0.25)
    assert h.v.parts.payloads.images == 0 and at(h, 0.0, 38.0) < 0.5  # on its way to the waypoint: no picture yet
    h.run(1.0, step=0.25)
    assert h.v.parts.payloads.images == 1 and h.v.current_seq == 3
    (cap,) = h.msgs("CAMERA_IMAGE_CAPTURED")
    lat, _ = offset(LAT, LON, 0.0, 40.0)
    assert abs(cap.lat - round(lat * 1e7)) < 10  # taken at the waypoint


def test_digicam_control_takes_a_picture_only_when_told_to_shoot():
    h = Harness("rover", services=("cam_ir",))
    h.upload(
        [
            (M.MAV_CMD_NAV_WAYPOINT, 0.0, 10.0, 0.0),
            (M.MAV_CMD_DO_DIGICAM_CONTROL, None, None, 0.0),
            (M.MAV_CMD_NAV_WAYPOINT, 0.0, 20.0, 0.0),
            (M.MAV_CMD_DO_DIGICAM_CONTROL, "shoot", None, 0.0),
            (M.MAV_CMD_NAV_WAYPOINT, 0.0, 30.0, 0.0),
        ]
    )
    start(h)
    h.run(60.0, until=lambda v: v.complete)
    assert h.v.complete and h.v.parts.payloads.images == 1  # item 2 has shooting_cmd 0: no picture
    assert (
        h.cmd(M.MAV_CMD_DO_DIGICAM_CONTROL, 0, 0, 0, 0, 0) == M.MAV_RESULT_ACCEPTED and h.v.parts.payloads.images == 1
    )
    assert (
        h.cmd(M.MAV_CMD_DO_DIGICAM_CONTROL, 0, 0, 0, 0, 1) == M.MAV_RESULT_ACCEPTED and h.v.parts.payloads.images == 2
    )


def test_of_commands_completing_at_once_only_the_last_reports_reaching():
    # ArduPilot's MISSION_ITEM_REACHED is one deferred slot: a NAV_DELAY and the DO_CHANGE_SPEED
    # that follows complete in one update, and only the latter is sent (measured, both vehicles)
    h = Harness("rover")
    h.upload(
        [
            (M.MAV_CMD_NAV_DELAY, None, None, 0.0, 1.0),
            (M.MAV_CMD_DO_CHANGE_SPEED, None, None, 0.0, 1.0, 3.0),
            (M.MAV_CMD_NAV_WAYPOINT, 0.0, 10.0, 0.0, 1.0),
        ]
    )
    start(h)
    h.run(30.0, until=lambda v: v.complete)
    assert [m.seq for m in h.msgs("MISSION_ITEM_REACHED")] == [2, 3]
    assert "Reached waypoint #3. Loiter for 1 seconds" in h.texts()


def test_condition_delay_holds_back_the_do_commands_after_it():
    h = Harness("rover")
    h.upload(
        [
            (M.MAV_CMD_NAV_WAYPOINT, 0.0, 40.0, 0.0),
            (M.MAV_CMD_CONDITION_DELAY, None, None, 0.0, 5.0),
            (M.MAV_CMD_DO_SET_RELAY, None, None, 0.0, 3.0, 1.0),
            (M.MAV_CMD_NAV_WAYPOINT, 0.0, 80.0, 0.0),
        ]
    )
    start(h)
    h.run(40.0, until=lambda v: v.current_seq == 4)  # item 1 reached after 10 s at 4 m/s
    h.run(4.0)
    assert h.v.parts.relays == {}  # the next waypoint is flown meanwhile: the delay holds DO commands only
    h.run(2.0)
    assert h.v.parts.relays == {3: True} and h.v.current_seq == 4


def test_payload_components_heartbeat_and_fail_on_the_wire():
    assert payload_map({"fly": 1, "cam_ir": 1, "cam_eo": 1, "marker": 1, "radio": 1}) == {
        "cam_ir": 100,
        "cam_eo": 101,
        "marker": 25,
    }
    h = Harness(services=("cam_ir", "marker"))
    h.run(2.0)
    assert {m.system_status for m in h.msgs("HEARTBEAT", 100)} == {M.MAV_STATE_ACTIVE}
    assert h.msgs("HEARTBEAT", 100)[0].type == M.MAV_TYPE_CAMERA
    h.v.apply(F.PayloadFailure(service="cam_ir", mode="critical"))
    h.v.apply(F.PayloadFailure(service="marker", mode="silent"))
    h.out.clear()
    h.run(3.0)
    assert {m.system_status for m in h.msgs("HEARTBEAT", 100)} == {M.MAV_STATE_CRITICAL}
    assert h.msgs("HEARTBEAT", 25) == []
    with pytest.raises(F.StubConfigError):
        h.v.apply(F.PayloadFailure(service="lidar"))


def test_blocked_way_stops_short_and_says_so():
    h = Harness("rover")
    h.upload([(M.MAV_CMD_NAV_WAYPOINT, 0.0, 50.0, 0.0)])
    h.v.apply(F.BlockedWay(seq=1, short_m=15.0))
    start(h)
    h.run(60.0)
    assert not h.v.complete and at(h, 0.0, 50.0) == pytest.approx(15.0, abs=0.5)
    assert any(t.startswith("Way blocked") and "#1" in t for t in h.texts())


def test_a_new_mission_lifts_a_blocked_way_once_the_vehicle_has_met_it():
    h = Harness("rover")
    h.v.apply(F.BlockedWay(seq=1, short_m=15.0))
    h.upload([(M.MAV_CMD_NAV_WAYPOINT, 0.0, 50.0, 0.0)])  # before it is met: the block stays
    start(h)
    h.run(30.0)
    assert at(h, 0.0, 50.0) == pytest.approx(15.0, abs=0.5)
    h.upload([(M.MAV_CMD_NAV_WAYPOINT, 0.0, 50.0, 0.0)])  # the GCS's way round, here the same item
    h.run(30.0)
    assert h.v.complete and at(h, 0.0, 50.0) < 1.0


def test_slow_vehicle_and_battery_drain_and_reboot():
    h = Harness("rover")
    h.upload([(M.MAV_CMD_NAV_WAYPOINT, 0.0, 400.0, 0.0)])
    h.v.apply(F.Slow(factor=0.5))
    start(h)
    h.run(10.0)
    assert at(h, 0.0, 0.0) == pytest.approx(20.0, abs=0.5)  # 4 m/s × 0.5 × 10 s
    h.v.apply(F.BatteryDrain(rate=10.0))
    h.run(9.0)
    assert h.v.parts.battery.level < 15.0 and "Battery 1 is low" in h.texts()
    h.v.apply(F.Reboot(silent_s=2.0))
    assert not h.v.armed and h.v.protocol.count() == 0 and h.v.parts.clock.boot_count == 2 and not h.v.link_up()
    h.run(2.0)
    assert h.v.link_up()


def test_hostile_values_are_refused_or_read_as_unset_and_telemetry_still_packs():
    from sitl_stub.transport import Encoder

    h = Harness()
    nan, huge = float("nan"), 1e30
    for cmd in (
        M.MAV_CMD_MISSION_START,
        M.MAV_CMD_DO_SET_MISSION_CURRENT,
        M.MAV_CMD_REQUEST_MESSAGE,
        M.MAV_CMD_SET_MESSAGE_INTERVAL,
        M.MAV_CMD_DO_SET_MODE,
        M.MAV_CMD_DO_REPOSITION,
    ):
        h.cmd(cmd, nan, nan, nan, nan, nan, nan, nan)
        h.cmd(cmd, huge, -huge, huge, huge, huge, huge, huge)
    assert h.cmd(M.MAV_CMD_DO_CHANGE_SPEED, 0, huge) == M.MAV_RESULT_ACCEPTED and h.v.parts.body.speed == 50.0
    h.send(M.MAVLink_mission_count_message(1, 1, 2, 0))
    h.send(M.MAVLink_mission_item_int_message(1, 1, 0, 0, 16, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0))
    h.send(M.MAVLink_mission_item_int_message(1, 1, 1, 6, 16, 0, 1, 0, 0, 0, 0, 2_000_000_000, 0, 10, 0))
    assert h.msgs("MISSION_ACK")[-1].type == M.MAV_MISSION_INVALID_PARAM5_X
    h.send(M.MAVLink_mission_count_message(1, 1, 2, 0))
    h.send(M.MAVLink_mission_item_int_message(1, 1, 0, 0, 16, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0))
    h.send(M.MAVLink_mission_item_int_message(1, 1, 1, 6, 16, 0, 1, 0, 0, 0, 0, 0, 0, nan, 0))
    assert h.msgs("MISSION_ACK")[-1].type == M.MAV_MISSION_INVALID_PARAM7
    # legacy float items: NaN params are refused like any; a huge param is kept as x86 casts it
    h.send(M.MAVLink_mission_count_message(1, 1, 3, 0))
    h.send(M.MAVLink_mission_item_message(1, 1, 0, 0, 16, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0))
    h.send(M.MAVLink_mission_item_message(1, 1, 1, 3, 22, 0, 1, nan, nan, nan, nan, 0, 0, 10, 0))
    assert h.msgs("MISSION_ACK")[-1].type == M.MAV_MISSION_INVALID_PARAM1
    h.send(M.MAVLink_mission_count_message(1, 1, 3, 0))
    h.send(M.MAVLink_mission_item_message(1, 1, 0, 0, 16, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0))
    h.send(M.MAVLink_mission_item_message(1, 1, 1, 3, 22, 0, 1, huge, 0, 0, nan, 0, 0, 10, 0))
    h.send(M.MAVLink_mission_item_message(1, 1, 2, 3, 177, 0, 1, 1, -huge, 0, 0, 0, 0, 0, 0))
    assert h.msgs("MISSION_ACK")[-1].type == M.MAV_MISSION_ACCEPTED
    start(h)
    h.run(30.0, until=lambda v: v.complete)
    assert h.v.complete and h.v.pos.alt == pytest.approx(10.0)
    enc = {}
    for compid, msg in h.out:
        enc.setdefault(compid, Encoder(1, compid)).encode(msg)  # raises if a field cannot pack


def test_reboot_command_acks_first_then_reboots_and_refuses_when_armed():
    h = Harness()
    h.upload([(M.MAV_CMD_NAV_TAKEOFF, None, None, 10.0)])
    h.cmd(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert h.cmd(M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1) == M.MAV_RESULT_FAILED
    h.cmd(M.MAV_CMD_COMPONENT_ARM_DISARM, 0)
    assert h.cmd(M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1) == M.MAV_RESULT_ACCEPTED
    assert h.v.parts.clock.boot_count == 1  # the ACK goes out before the reboot
    h.run(0.5)
    assert h.v.parts.clock.boot_count == 2 and h.v.protocol.count() == 1


def test_parameters_list_read_and_set_like_ardupilot():
    h = Harness()
    values = [m for _, m in h.send(M.MAVLink_param_request_list_message(1, 1))]
    names = [m.param_id for m in values]
    assert "WPNAV_SPEED" in names and "MAV_SYSID" in names and "AUTO_OPTIONS" in names
    assert {m.param_count for m in values} == {len(values)} and [m.param_index for m in values] == list(
        range(len(values))
    )
    (speed,) = [m for _, m in h.send(M.MAVLink_param_request_read_message(1, 1, b"WPNAV_SPEED", -1))]
    assert speed.param_value == 1000.0  # cm/s
    (echo,) = [m for _, m in h.send(M.MAVLink_param_set_message(1, 1, b"WPNAV_SPEED", 500.0, 9))]
    assert echo.param_value == 500.0 and h.v.parts.body.speed == 5.0
    (kept,) = [m for _, m in h.send(M.MAVLink_param_set_message(1, 1, b"MAV_SYSID", 9.0, 4))]
    assert kept.param_value == 1.0  # read-only here: the value in force comes back
    assert h.send(M.MAVLink_param_set_message(1, 1, b"NO_SUCH_PARAM", 1.0, 9)) == []
    rover = Harness("rover")
    (wp,) = [m for _, m in rover.send(M.MAVLink_param_set_message(1, 1, b"WP_SPEED", 2.5, 9))]
    assert wp.param_value == 2.5 and rover.v.parts.body.speed == 2.5


def test_clearing_the_mission_is_refused_while_it_runs():
    h = Harness("rover")
    h.upload([(M.MAV_CMD_NAV_WAYPOINT, 0.0, 100.0, 0.0)])
    start(h)
    h.run(2.0)
    h.send(M.MAVLink_mission_clear_all_message(1, 1, 0))
    assert h.msgs("MISSION_ACK")[-1].type == M.MAV_MISSION_ERROR and len(h.v.protocol.items()) == 2
    h.cmd(M.MAV_CMD_DO_SET_MODE, 1, ROVER_MODES["HOLD"])
    h.send(M.MAVLink_mission_clear_all_message(1, 1, 0))
    assert h.msgs("MISSION_ACK")[-1].type == M.MAV_MISSION_ACCEPTED and len(h.v.protocol.items()) == 0


def test_set_current_to_a_do_item_while_disarmed_echoes_that_seq_not_started():
    # ArduCopter 4.7 SITL (tests/sitl/test_stub_matches_ardupilot.py): MISSION_SET_CURRENT is answered with
    # the seq asked for, NOT_STARTED; AP_Mission holds the next nav command, which the stream then shows
    for kind, items in (
        ("copter", [(M.MAV_CMD_NAV_TAKEOFF, None, None, 10.0)]),
        ("rover", [(M.MAV_CMD_NAV_WAYPOINT, 5.0, 0.0, 0.0)]),
    ):
        h = Harness(kind)
        h.upload(
            [
                *items,
                (M.MAV_CMD_DO_CHANGE_SPEED, None, None, 0.0, 1.0, 3.0),
                (M.MAV_CMD_NAV_WAYPOINT, 20.0, 0.0, 10.0),
                (M.MAV_CMD_NAV_WAYPOINT, 40.0, 0.0, 10.0),
            ]
        )
        got = h.send(M.MAVLink_mission_set_current_message(1, 1, 2))
        cur = [m for _, m in got if m.get_type() == "MISSION_CURRENT"]
        assert [(m.seq, m.mission_state) for m in cur] == [(2, M.MISSION_STATE_NOT_STARTED)], kind
        h.ask("MISSION_CURRENT", hz=1.0)
        h.run(2.0)
        streamed = h.msgs("MISSION_CURRENT")[-1]
        assert (streamed.seq, streamed.mission_state) == (3, M.MISSION_STATE_NOT_STARTED), kind


def test_mission_state_reads_ap_missions_state_and_a_paused_copter():
    # GCS_MAVLINK::mission_state: stopped (AUTO left mid-mission) is NOT_STARTED, running ACTIVE; ArduCopter
    # says PAUSED while DO_PAUSE_CONTINUE holds it (ArduRover refuses that command: docs/sitl-stub.md)
    for kind in ("copter", "rover"):
        h = Harness(kind)
        first = [(M.MAV_CMD_NAV_TAKEOFF, None, None, 10.0)] if kind == "copter" else []
        h.upload([*first, (M.MAV_CMD_NAV_WAYPOINT, 0.0, 300.0, 10.0), (M.MAV_CMD_NAV_WAYPOINT, 0.0, 0.0, 10.0)])
        h.ask("MISSION_CURRENT", hz=2.0)
        start(h)
        wp, alt = len(first) + 1, 9.0 if first else 0.0
        h.run(60.0, until=lambda v, wp=wp, alt=alt: v.current_seq == wp and v.pos.alt >= alt)
        h.run(2.0)
        assert h.msgs("MISSION_CURRENT")[-1].mission_state == M.MISSION_STATE_ACTIVE, kind
        if kind == "copter":
            assert h.cmd(M.MAV_CMD_DO_PAUSE_CONTINUE, 0) == M.MAV_RESULT_ACCEPTED
            h.run(1.0)
            assert h.msgs("MISSION_CURRENT")[-1].mission_state == M.MISSION_STATE_PAUSED
            assert h.cmd(M.MAV_CMD_DO_PAUSE_CONTINUE, 1) == M.MAV_RESULT_ACCEPTED
            h.run(1.0)
            assert h.msgs("MISSION_CURRENT")[-1].mission_state == M.MISSION_STATE_ACTIVE
        assert h.cmd(M.MAV_CMD_DO_SET_MODE, 1, h.v.parts.modes.modes["LOITER"]) == M.MAV_RESULT_ACCEPTED
        h.run(1.0)
        cur = h.msgs("MISSION_CURRENT")[-1]
        assert (cur.seq, cur.mission_state) == (wp, M.MISSION_STATE_NOT_STARTED), kind


def test_frames_from_a_sysid_not_its_gcs_are_dropped_without_an_answer():
    # ArduPilot's accept_packet with MAV_OPTIONS bit 0: only its own sysid and MAV_GCS_SYSID (255) are handled
    h = Harness(services=("cam_ir",))
    h.upload([(M.MAV_CMD_NAV_TAKEOFF, None, None, 10.0), (M.MAV_CMD_NAV_WAYPOINT, 50.0, 0.0, 10.0)])
    for msg in (
        M.MAVLink_command_long_message(1, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, COPTER_MODES["GUIDED"], 0, 0, 0, 0, 0),
        M.MAVLink_command_long_message(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 21196, 0, 0, 0, 0, 0),
        M.MAVLink_command_long_message(1, 100, M.MAV_CMD_IMAGE_START_CAPTURE, 0, 0, 0, 1, 0, 0, 0, 0),
        M.MAVLink_set_mode_message(1, 1, COPTER_MODES["LOITER"]),
        M.MAVLink_mission_clear_all_message(1, 1, 0),
        M.MAVLink_mission_set_current_message(1, 1, 2),
        M.MAVLink_param_request_list_message(1, 1),
    ):
        assert h.v.handle(wire(msg, sysid=254), h.now) == []
    assert h.v.gcs.ignored == {254: 7}
    assert (h.v.mode, h.v.armed, h.v.parts.payloads.images, len(h.v.parts.mission.mission_items())) == (
        COPTER_MODES["STABILIZE"],
        False,
        0,
        3,
    )
    # its own components and its GCS are obeyed
    assert h.v.handle(wire(M.MAVLink_param_request_list_message(1, 1), sysid=1, compid=191), h.now)
    assert h.cmd(M.MAV_CMD_DO_SET_MODE, 1, COPTER_MODES["GUIDED"]) == M.MAV_RESULT_ACCEPTED
    other = SimVehicle(VehicleSpec(kind="copter", sysid=1, lat=LAT, lon=LON), gcs=frozenset({245}))
    assert other.handle(wire(M.MAVLink_param_request_list_message(1, 1)), 0.0) == []  # 255 is not its GCS now
    assert other.handle(wire(M.MAVLink_param_request_list_message(1, 1), sysid=245), 0.0)


def _feedback_run(h: Harness) -> list:
    h.upload(
        [
            (M.MAV_CMD_NAV_TAKEOFF, None, None, 10.0),
            (M.MAV_CMD_DO_SET_CAM_TRIGG_DIST, None, None, 0.0, 20.0),  # on, every 20 m
            (M.MAV_CMD_NAV_WAYPOINT, 0.0, 100.0, 10.0),
            (M.MAV_CMD_DO_SET_CAM_TRIGG_DIST, None, None, 0.0, 0.0),  # off
            (M.MAV_CMD_NAV_WAYPOINT, 0.0, 0.0, 10.0),
        ]
    )
    start(h)
    h.run(120.0, until=lambda v: v.complete)
    assert h.v.complete
    return h.msgs("CAMERA_FEEDBACK", 1)


def test_a_distance_trigger_takes_a_picture_every_n_metres_and_reports_camera_feedback():
    # AP_Camera: DO_SET_CAM_TRIGG_DIST 20 notes where the vehicle is, then takes a picture each time it is 20 m
    # (horizontally) from the last one; 0 stops it. Each picture: CAMERA_FEEDBACK from the autopilot.
    h = Harness(services=("cam_eo",))
    feedback = _feedback_run(h)
    assert 4 <= len(feedback) <= 5  # 100 m at 20 m, checked every 0.2 s (2 m at 10 m/s)
    assert [m.img_idx for m in feedback] == list(range(1, len(feedback) + 1))
    spots = [Position(lat=m.lat / 1e7, lon=m.lng / 1e7) for m in feedback]
    gaps = [horizontal_distance(a, b) for a, b in itertools.pairwise(spots)]
    assert all(19.9 <= g <= 22.5 for g in gaps), gaps  # degE7 rounding, 2 m steps
    assert all(abs(m.alt_rel - 10.0) < 0.1 and abs(m.alt_msl - 110.0) < 0.1 for m in feedback)
    assert all(abs(m.lng / 1e7 - LON) < 1e-6 for m in feedback)  # on the lane north, none on the way back
    assert max(m.lat for m in feedback) / 1e7 - LAT < 101.0 / 111_000
    assert h.v.parts.payloads.images == len(feedback) and h.v.parts.payloads.trigg_dist == 0.0


def test_the_distance_trigger_by_command_shoots_once_with_param3():
    h = Harness(services=("cam_eo",))
    assert h.cmd(M.MAV_CMD_DO_SET_CAM_TRIGG_DIST, 15.0, 0, 1) == M.MAV_RESULT_ACCEPTED
    assert [m.img_idx for m in h.msgs("CAMERA_FEEDBACK", 1)] == [1]  # param3 1: one at once
    assert h.v.parts.payloads.trigg_dist == 15.0
    assert h.cmd(M.MAV_CMD_DO_SET_CAM_TRIGG_DIST, 0) == M.MAV_RESULT_ACCEPTED and h.v.parts.payloads.trigg_dist == 0
    # no camera, no report (ArduPilot without CAM1_TYPE has no camera backend)
    bare = Harness()
    assert bare.cmd(M.MAV_CMD_DO_SET_CAM_TRIGG_DIST, 15.0, 0, 1) == M.MAV_RESULT_ACCEPTED
    assert not bare.msgs("CAMERA_FEEDBACK")
