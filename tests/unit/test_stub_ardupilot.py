"""ArduPilot 4.7 behaviours measured on SITL, each reproduced by a stub vehicle without sockets:
boot, mode and arming rules per vehicle, AUTO_OPTIONS, auto-disarm, telemetry only on request,
the texts that go with progress, and a mission changed under a running vehicle."""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_stub.vehicle import COPTER_MODES, ROVER_INITIALISING, ROVER_MODES
from tests.unit.test_stub_vehicle import Harness, at, start

M = mavlink
ARM = M.MAV_CMD_COMPONENT_ARM_DISARM
SET_MODE = M.MAV_CMD_DO_SET_MODE
WP, TAKEOFF = M.MAV_CMD_NAV_WAYPOINT, M.MAV_CMD_NAV_TAKEOFF


def heartbeats(h: Harness) -> list:
    return h.msgs("HEARTBEAT", 1)


def test_copter_boots_in_mav_state_boot_and_refuses_missions_until_its_store_is_up():
    h = Harness(boot_time=0.5)
    h.run(0.2, step=0.1)
    assert {m.system_status for m in heartbeats(h)} == {M.MAV_STATE_BOOT}
    h.send(M.MAVLink_mission_count_message(1, 1, 2, 0))
    assert h.msgs("MISSION_ACK")[-1].type == M.MAV_MISSION_NO_SPACE
    assert h.texts()[-1] == "Only 0 items are supported"
    assert h.cmd(ARM, 1) == M.MAV_RESULT_FAILED
    h.run(1.5, step=0.1)
    assert heartbeats(h)[-1].system_status == M.MAV_STATE_STANDBY
    h.send(M.MAVLink_mission_count_message(1, 1, 2, 0))
    assert h.msgs("MISSION_REQUEST_INT")[-1].seq == 0


def test_rover_boots_calibrating_in_initialising_then_is_active_in_manual():
    h = Harness("rover", boot_time=0.5)
    h.run(0.2, step=0.1)
    first = heartbeats(h)[0]
    assert (first.system_status, first.custom_mode) == (M.MAV_STATE_CALIBRATING, ROVER_INITIALISING)
    h.run(1.5, step=0.1)
    last = heartbeats(h)[-1]
    # a rover is ACTIVE in any mode but HOLD, armed or not (Rover's vehicle_system_status)
    assert (last.system_status, last.custom_mode) == (M.MAV_STATE_ACTIVE, ROVER_MODES["MANUAL"])
    h.cmd(SET_MODE, 1, ROVER_MODES["HOLD"])
    h.run(1.0)
    assert heartbeats(h)[-1].system_status == M.MAV_STATE_STANDBY


def test_a_vehicle_spec_can_set_its_own_boot_time():
    from sitl_stub.vehicle import SimVehicle, VehicleSpec

    v = SimVehicle(VehicleSpec(kind="copter", sysid=1, lat=1.0, lon=1.0, boot_time=3.0), boot_time=0.5)
    v.advance(2.0, 0.0)
    assert v.parts.clock.booting
    v.advance(1.5, 0.0)
    assert not v.parts.clock.booting


def test_rover_arms_without_a_position_but_then_refuses_modes_that_need_one():
    h = Harness("rover", ready_after=30.0)
    h.upload([(WP, 0.0, 20.0, 0.0)])
    assert h.cmd(ARM, 1) == M.MAV_RESULT_ACCEPTED and h.texts()[-1] == "Throttle armed"
    for name in ("AUTO", "GUIDED", "RTL", "SMART_RTL", "LOITER"):
        assert h.cmd(SET_MODE, 1, ROVER_MODES[name]) == M.MAV_RESULT_FAILED, name
        assert h.texts()[-1] == "Flight mode change failed"
    for name in ("HOLD", "ACRO", "STEERING", "MANUAL"):
        assert h.cmd(SET_MODE, 1, ROVER_MODES[name]) == M.MAV_RESULT_ACCEPTED, name
    h.run(1.0)
    assert heartbeats(h)[-1].system_status == M.MAV_STATE_CRITICAL  # EKF failsafe while armed without position
    # the other way round works: AUTO while disarmed (no check), then arm once it has a position
    assert h.cmd(ARM, 0) == M.MAV_RESULT_ACCEPTED and h.texts()[-1] == "Throttle disarmed"
    assert h.cmd(SET_MODE, 1, ROVER_MODES["AUTO"]) == M.MAV_RESULT_ACCEPTED
    assert h.cmd(ARM, 1) == M.MAV_RESULT_FAILED
    assert h.texts()[-1] == "Arm: AHRS: not using configured AHRS type"  # in AUTO it needs the position
    h.run(30.0)
    assert h.cmd(ARM, 1) == M.MAV_RESULT_ACCEPTED
    h.run(10.0)
    assert at(h, 0.0, 20.0) < 0.5 and "Reached waypoint #1" in h.texts()


def test_rover_refuses_auto_without_a_mission_even_disarmed():
    h = Harness("rover")
    assert h.cmd(SET_MODE, 1, ROVER_MODES["AUTO"]) == M.MAV_RESULT_FAILED
    assert h.texts()[-2:] == ["No Mission. Can't set AUTO.", "Flight mode change failed"]
    h.send(M.MAVLink_set_mode_message(1, 1, ROVER_MODES["AUTO"]))  # legacy SET_MODE: no ACK, same refusal
    h.run(1.0)
    assert heartbeats(h)[-1].custom_mode == ROVER_MODES["MANUAL"]


def test_copter_needs_a_position_to_arm_in_position_modes_and_to_enter_them_armed():
    h = Harness(ready_after=60.0)
    h.cmd(SET_MODE, 1, COPTER_MODES["GUIDED"])  # disarmed: accepted
    assert h.cmd(ARM, 1) == M.MAV_RESULT_FAILED and h.texts()[-1] == "Arm: Need Position Estimate"
    h.cmd(SET_MODE, 1, COPTER_MODES["STABILIZE"])
    assert h.cmd(ARM, 1) == M.MAV_RESULT_ACCEPTED and h.texts()[-1] == "Arming motors"
    for name in ("GUIDED", "LOITER", "AUTO", "RTL"):
        assert h.cmd(SET_MODE, 1, COPTER_MODES[name]) == M.MAV_RESULT_FAILED
        assert h.texts()[-1] == f"Mode change to {name} failed: requires position"
    assert h.cmd(SET_MODE, 1, COPTER_MODES["ALT_HOLD"]) == M.MAV_RESULT_ACCEPTED
    # armed on the ground with the throttle down it disarms itself after DISARM_DELAY (10 s)
    h.run(9.0)
    assert h.v.armed
    h.run(2.0)
    assert not h.v.armed and h.texts()[-1] == "Disarming motors"
    h.run(20.0)  # every 30 s while it cannot arm, the pre-arm check says why
    assert "PreArm: Need Position Estimate" in h.texts()


def test_copter_arms_in_auto_only_with_auto_options_and_waits_for_mission_start():
    h = Harness()
    assert h.cmd(SET_MODE, 1, COPTER_MODES["AUTO"]) == M.MAV_RESULT_ACCEPTED  # even with no mission
    assert h.cmd(ARM, 1) == M.MAV_RESULT_FAILED and h.texts()[-1] == "Arm: Mode requires mission"
    h.upload([(TAKEOFF, None, None, 10.0), (WP, 50.0, 0.0, 10.0)])
    assert h.cmd(ARM, 1) == M.MAV_RESULT_FAILED and h.texts()[-1] == "Arm: AUTO mode not armable"
    for mode in ("RTL", "LAND"):
        h.cmd(SET_MODE, 1, COPTER_MODES[mode])
        assert h.cmd(ARM, 1) == M.MAV_RESULT_FAILED and h.texts()[-1] == f"Arm: {mode} mode not armable"
    h.cmd(SET_MODE, 1, COPTER_MODES["AUTO"])
    h.send(M.MAVLink_param_set_message(1, 1, b"AUTO_OPTIONS", 1, M.MAV_PARAM_TYPE_INT32))
    assert h.cmd(ARM, 1) == M.MAV_RESULT_ACCEPTED
    h.run(5.0)
    assert h.v.armed and h.v.pos.alt == 0.0  # armed in AUTO it waits for MISSION_START
    assert h.cmd(M.MAV_CMD_MISSION_START) == M.MAV_RESULT_ACCEPTED
    h.run(3.0)
    assert h.v.pos.alt > 5.0


def test_copter_auto_options_bit_1_takes_off_on_arming_and_waiting_too_long_disarms():
    h = Harness()
    h.upload([(TAKEOFF, None, None, 10.0), (WP, 50.0, 0.0, 10.0)])
    h.cmd(SET_MODE, 1, COPTER_MODES["AUTO"])
    h.send(M.MAVLink_param_set_message(1, 1, b"AUTO_OPTIONS", 3, M.MAV_PARAM_TYPE_INT32))
    assert h.cmd(ARM, 1) == M.MAV_RESULT_ACCEPTED
    h.run(2.0)
    assert h.v.pos.alt > 3.0
    g = Harness()  # the GCS's way (GUIDED, arm, AUTO) but no MISSION_START: it disarms after 10 s
    g.upload([(TAKEOFF, None, None, 10.0), (WP, 50.0, 0.0, 10.0)])
    g.cmd(SET_MODE, 1, COPTER_MODES["GUIDED"])
    g.cmd(ARM, 1)
    assert g.cmd(SET_MODE, 1, COPTER_MODES["AUTO"]) == M.MAV_RESULT_ACCEPTED
    assert g.texts()[-1] == "Mission: 1 Takeoff"  # the mission starts on entering AUTO
    g.run(11.0)
    assert not g.v.armed and g.v.pos.alt == 0.0


def test_a_rover_streams_its_default_groups_at_1_hz_once_booted():
    h = Harness("rover", boot_time=2.0)
    h.run(1.5)
    assert {m.get_type() for _, m in h.out} == {"HEARTBEAT"}
    h.out.clear()
    h.run(10.0)
    for kind in ("SYS_STATUS", "GLOBAL_POSITION_INT", "MISSION_CURRENT", "GPS_RAW_INT"):  # Rover's SR0_* are 1
        assert 9 <= len(h.msgs(kind)) <= 11, kind
    h.ask("GLOBAL_POSITION_INT", hz=4.0)
    h.out.clear()
    h.run(5.0, step=0.05)
    assert 19 <= len(h.msgs("GLOBAL_POSITION_INT")) <= 21 and 4 <= len(h.msgs("SYS_STATUS")) <= 6


def test_a_copter_sends_telemetry_only_once_asked_for():
    h = Harness(services=("cam_ir",))
    h.run(10.0)
    unasked = {(c, m.get_type()) for c, m in h.out}
    # heartbeats (the vehicle's and its camera's), and home and the EKF origin once set
    assert unasked == {(1, "HEARTBEAT"), (100, "HEARTBEAT"), (1, "HOME_POSITION"), (1, "GPS_GLOBAL_ORIGIN")}
    assert len(h.msgs("HOME_POSITION")) == 1
    h.out.clear()
    h.ask("GLOBAL_POSITION_INT", hz=2.0)
    h.send(M.MAVLink_request_data_stream_message(1, 1, M.MAV_DATA_STREAM_EXTENDED_STATUS, 1, 1))
    h.run(10.0)
    assert 19 <= len(h.msgs("GLOBAL_POSITION_INT")) <= 21  # 2 Hz of simulated time
    for kind in ("SYS_STATUS", "MISSION_CURRENT", "GPS_RAW_INT"):
        assert 9 <= len(h.msgs(kind)) <= 11, kind
    h.send(M.MAVLink_request_data_stream_message(1, 1, M.MAV_DATA_STREAM_EXTENDED_STATUS, 0, 0))
    h.out.clear()
    h.run(5.0)
    assert h.msgs("SYS_STATUS") == [] and len(h.msgs("GLOBAL_POSITION_INT")) >= 9
    h.cmd(M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1)
    h.run(1.0)
    h.out.clear()
    h.run(5.0)
    assert h.msgs("GLOBAL_POSITION_INT") == []  # a reboot forgets what was asked


def test_reached_texts_are_each_vehicles_own():
    c = Harness()
    c.upload([(TAKEOFF, None, None, 5.0), (M.MAV_CMD_NAV_LOITER_TIME, 0.0, 20.0, 5.0, 2.0), (WP, 0.0, 0.0, 5.0)])
    start(c)
    c.run(60.0, until=lambda v: v.complete)
    assert [m.seq for m in c.msgs("MISSION_ITEM_REACHED")] == [1, 2, 3]
    assert [t for t in c.texts() if t.startswith("Reached")] == ["Reached command #2", "Reached command #3"]
    assert "Mission Complete" not in c.texts() and c.v.armed and c.v.pos.alt > 4.0  # hovers in AUTO
    r = Harness("rover")
    r.upload([(M.MAV_CMD_NAV_LOITER_TIME, 0.0, 20.0, 0.0, 2.0), (WP, 0.0, 0.0, 0.0)])
    start(r)
    r.run(60.0, until=lambda v: v.complete)
    assert [m.seq for m in r.msgs("MISSION_ITEM_REACHED")] == [1, 2]
    said = [t for t in r.texts() if t.startswith(("Reached", "Finished", "Mission C"))]
    assert said == [
        "Reached waypoint #1. Loiter for 2 seconds",
        "Finished active loiter",
        "Reached waypoint #2",
        "Mission Complete",
    ]


def test_a_mission_changed_under_a_running_rover_restarts_its_current_command():
    h = Harness("rover")
    h.upload([(WP, 0.0, 20.0, 0.0), (WP, 0.0, 40.0, 0.0)])
    start(h)
    h.run(2.0)
    assert h.v.current_seq == 1
    h.upload([(WP, 20.0, 0.0, 0.0), (WP, 40.0, 0.0, 0.0)])  # items are written as they arrive
    h.run(0.5)
    assert h.texts()[-2:] == ["Auto mission changed, restarted command", "Mission: 1 WP"]
    h.run(30.0, until=lambda v: v.complete)
    assert at(h, 40.0, 0.0) < 0.5  # flew the new items from the current index on
    h.upload([(WP, 0.0, 10.0, 0.0)])
    h.send(M.MAVLink_mission_count_message(1, 1, 0, 0))  # emptied while it runs: accepted (measured)
    assert h.msgs("MISSION_ACK")[-1].type == M.MAV_MISSION_ACCEPTED and h.v.protocol.count() == 0
