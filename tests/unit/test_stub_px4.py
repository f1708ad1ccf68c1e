"""A stub vehicle in PX4 mode without sockets: PX4's heartbeat and custom modes, a mission without home
(item 0 is the first command), PX4's storage and refusals, and a PX4 copter flying its mission the way
the GCS starts PX4 (AUTO.MISSION, then arm). Each rule was measured on PX4 SITL (tests/sitl/test_stub_matches_px4.py)."""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_stub.cli import build_parser, make_fleet
from sitl_stub.firmware.px4 import AUTO_LOITER, AUTO_MISSION, pack
from sitl_stub.kinematics import offset
from sitl_stub.missionfile import parse_vehicles
from tests.unit.test_stub_vehicle import LAT, LON, Harness

M = mavlink
TAKEOFF, WP, LAND, SERVO, SPEED = (
    M.MAV_CMD_NAV_TAKEOFF,
    M.MAV_CMD_NAV_WAYPOINT,
    M.MAV_CMD_NAV_LAND,
    M.MAV_CMD_DO_SET_SERVO,
    M.MAV_CMD_DO_CHANGE_SPEED,
)


def px4(kind: str = "copter", **kw) -> Harness:
    return Harness(kind, firmware="px4", **kw)


def item(seq: int, cmd: int, east: float | None = None, north: float = 0.0, z: float = 0.0, p=(0, 0, 0, 0), frame=3):
    x = y = 0
    if east is not None:
        lat, lon = offset(LAT, LON, east, north)
        x, y = round(lat * 1e7), round(lon * 1e7)
    return M.MAVLink_mission_item_int_message(1, 1, seq, frame, cmd, 0, 1, *p, x, y, z, 0)


def upload(h: Harness, items: list) -> int:
    h.send(M.MAVLink_mission_count_message(1, 1, len(items), 0))
    for _ in range(len(items) + 1):
        asked = [m for _, m in h.out if m.get_type() in ("MISSION_REQUEST_INT", "MISSION_ACK")]
        if asked and asked[-1].get_type() == "MISSION_ACK":
            break
        h.send(items[asked[-1].seq])
    return h.msgs("MISSION_ACK")[-1].type


def download(h: Harness) -> list:
    h.send(M.MAVLink_mission_request_list_message(1, 1, 0))
    count = h.msgs("MISSION_COUNT")[-1].count
    out = []
    for seq in range(count):
        h.send(M.MAVLink_mission_request_int_message(1, 1, seq, 0))
        out.append(h.msgs("MISSION_ITEM_INT")[-1])
    return out


def flight(h: Harness) -> list:
    return [
        item(0, TAKEOFF, z=5.0),
        item(1, WP, 0.0, 20.0, 5.0, p=(1.5, 0, 0, 0)),
        item(2, SPEED, p=(1, 4, -1, 0), frame=M.MAV_FRAME_MISSION),
        item(3, LAND, 0.0, 20.0),
    ]


def test_px4_heartbeat_custom_modes_and_boot():
    h = px4(boot_time=1.0)
    h.run(0.5)
    first = h.msgs("HEARTBEAT", 1)[0]
    assert (first.autopilot, first.system_status, first.custom_mode) == (
        M.MAV_AUTOPILOT_PX4,
        M.MAV_STATE_UNINIT,
        AUTO_LOITER,
    )
    h.run(2.0)
    hb = h.msgs("HEARTBEAT", 1)[-1]
    assert (hb.type, hb.system_status, hb.base_mode) == (M.MAV_TYPE_QUADROTOR, M.MAV_STATE_STANDBY, 29)
    assert h.cmd(M.MAV_CMD_DO_SET_MODE, 1, 3, 0) == M.MAV_RESULT_ACCEPTED  # POSCTL
    h.run(1.0)
    hb = h.msgs("HEARTBEAT", 1)[-1]
    assert (hb.custom_mode, hb.base_mode) == (pack(3), 81)
    assert h.v.snapshot().mode_name == "POSCTL" and h.v.snapshot().firmware == "px4"
    assert h.cmd(M.MAV_CMD_DO_SET_MODE, 1, 6, 0) == M.MAV_RESULT_ACCEPTED  # OFFBOARD, disarmed


def test_px4_refuses_offboard_when_armed_in_its_own_words():
    h = px4("rover", ready_after=0.5)
    h.run(1.0)
    assert h.cmd(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED  # in AUTO.LOITER
    assert h.cmd(M.MAV_CMD_DO_SET_MODE, 1, 6, 0) == M.MAV_RESULT_TEMPORARILY_REJECTED  # no offboard setpoints
    assert h.texts()[-1] == "Switching to Offboard is currently not available\t"
    assert h.v.mode == AUTO_LOITER


def test_px4_mission_has_no_home_keeps_frames_and_refuses_what_px4_refuses():
    h = px4()
    h.run(1.0)
    assert upload(h, flight(h)) == M.MAV_MISSION_ACCEPTED
    assert "Flight plan received" not in h.texts()  # PX4 says nothing
    back = download(h)
    assert [m.command for m in back] == [TAKEOFF, WP, SPEED, LAND]
    assert [m.frame for m in back] == [6, 6, 2, 6] and [m.current for m in back] == [1, 0, 0, 0]
    assert (back[1].param1, back[2].param3) == (1.5, -1.0)
    # a servo item: UNSUPPORTED, and the mission stays as it was (PX4 writes the new one aside)
    assert upload(h, [item(0, TAKEOFF, z=5.0), item(1, SERVO, p=(9, 1900, 0, 0), frame=2)]) == M.MAV_MISSION_UNSUPPORTED
    assert h.texts()[-1] == "IGN MISSION_ITEM: Invalid item\t"
    assert [m.command for m in download(h)] == [TAKEOFF, WP, SPEED, LAND]
    # no partial writes: no answer at all
    before = len(h.out)
    h.send(M.MAVLink_mission_write_partial_list_message(1, 1, 1, 1, 0))
    assert h.out[before:] == []
    assert h.cmd(M.MAV_CMD_DO_SET_MISSION_CURRENT, 2) == M.MAV_RESULT_UNSUPPORTED
    assert h.cmd(M.MAV_CMD_DO_SET_SERVO, 9, 1500) == M.MAV_RESULT_UNSUPPORTED
    h.send(M.MAVLink_mission_set_current_message(1, 1, 1))
    cur = h.msgs("MISSION_CURRENT")[-1]
    assert (cur.seq, cur.total, cur.mission_state, cur.mission_mode) == (1, 4, M.MISSION_STATE_NOT_STARTED, 2)
    assert [m.current for m in download(h)] == [0, 1, 0, 0]


def test_px4_copter_flies_its_mission_from_auto_mission_then_arm():
    h = px4(ready_after=1.0)
    h.run(2.0)
    assert upload(h, flight(h)) == M.MAV_MISSION_ACCEPTED
    assert h.cmd(M.MAV_CMD_DO_SET_MODE, 1, 4, 4) == M.MAV_RESULT_ACCEPTED
    assert h.cmd(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED  # PX4 arms in AUTO.MISSION
    h.run(5.0)
    assert h.v.pos.alt > 1.0  # it took off by itself
    h.run(60.0, until=lambda v: not v.armed)
    assert not h.v.armed and h.v.parts.body.landed and h.v.mode == AUTO_MISSION
    # MISSION_ITEM_REACHED in PX4's numbers: the take-off is 0, the speed change after the waypoint 2
    reached = [m.seq for m in h.msgs("MISSION_ITEM_REACHED")]
    assert reached[:2] == [0, 2] and tuple(reached) == h.v.snapshot().reached


def test_px4_mission_start_arms_and_is_denied_without_a_mission():
    h = px4(ready_after=1.0)
    h.run(2.0)
    assert h.cmd(M.MAV_CMD_MISSION_START) == M.MAV_RESULT_DENIED
    assert upload(h, flight(h)) == M.MAV_MISSION_ACCEPTED
    assert h.cmd(M.MAV_CMD_MISSION_START) == M.MAV_RESULT_ACCEPTED
    assert h.v.armed and h.v.mode == AUTO_MISSION


def test_a_px4_vehicle_from_the_command_line_and_from_a_mission_file():
    args = build_parser().parse_args(
        [
            *("--vehicle", "copter:11:px4", "--vehicle", "rover:12:cam_eo"),
            *("--vehicle", "rover:13:px4:cam_eo,marker", "--link", "udpout://127.0.0.1:0"),
        ]
    )
    fleet = make_fleet(args)
    assert {s: v.firmware.name for s, v in fleet.vehicles.items()} == {11: "px4", 12: "ardupilot", 13: "px4"}
    assert [p.service for p in fleet.vehicles[13].payloads] == ["cam_eo", "marker"]
    specs = parse_vehicles(
        {
            "origin": {"lat": LAT, "lon": LON},
            "vehicles": {"q": {"kind": "copter", "sysid": 1, "firmware": "PX4"}, "r": {"kind": "rover", "sysid": 2}},
        }
    )
    assert [s.firmware for s in specs] == ["px4", "ardupilot"]


def test_px4_set_current_to_a_do_item_keeps_that_index_not_started():
    # MavlinkMissionManager keeps the index it is set to, a DO item's too, until the navigator runs it
    for kind in ("copter", "rover"):
        h = px4(kind)
        h.run(1.0)
        assert upload(h, flight(h)) == M.MAV_MISSION_ACCEPTED
        h.send(M.MAVLink_mission_set_current_message(1, 1, 2))  # DO_CHANGE_SPEED
        cur = h.msgs("MISSION_CURRENT")[-1]
        assert (cur.seq, cur.mission_state) == (2, M.MISSION_STATE_NOT_STARTED), kind
        h.run(2.0)
        cur = h.msgs("MISSION_CURRENT")[-1]
        assert (cur.seq, cur.mission_state) == (2, M.MISSION_STATE_NOT_STARTED), kind
        assert [m.current for m in download(h)] == [0, 0, 1, 0], kind


def test_px4_distance_trigger_reports_camera_trigger_counting_from_0():
    h = px4(services=("cam_eo",), ready_after=1.0)
    h.run(2.0)
    lane = [
        item(0, TAKEOFF, z=10.0),
        item(1, M.MAV_CMD_DO_SET_CAM_TRIGG_DIST, p=(20, 0, 0, 0), frame=2),
        item(2, WP, 0.0, 100.0, 10.0),
        item(3, M.MAV_CMD_DO_SET_CAM_TRIGG_DIST, p=(0, 0, 0, 0), frame=2),
        item(4, WP, 0.0, 0.0, 10.0),
    ]
    assert upload(h, lane) == M.MAV_MISSION_ACCEPTED
    assert h.cmd(M.MAV_CMD_DO_SET_MODE, 1, 4, 4) == M.MAV_RESULT_ACCEPTED
    assert h.cmd(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    h.run(120.0, until=lambda v: v.complete)
    triggers = h.msgs("CAMERA_TRIGGER", 1)
    assert 4 <= len(triggers) <= 5 and [m.seq for m in triggers] == list(range(len(triggers)))
    assert not h.msgs("CAMERA_FEEDBACK")
