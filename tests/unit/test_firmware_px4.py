"""PX4's firmware rules (vehicles/firmware/px4.py): modes packed in custom_mode, the GCS's mode roles, what
it keeps of an item (as PX4 SITL read items back), what it refuses, and a file's `firmware:` key."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from missions.errors import ElaiaError
from missions.loader import parse_mission
from vehicles.checks import CHECKS
from vehicles.firmware import ARDUPILOT, PX4_FIRMWARE, differences, firmware_of, stated_mismatch
from vehicles.firmware.px4 import pack
from vehicles.items import MissionItem

C = mavlink
PX4 = PX4_FIRMWARE


def test_px4_is_chosen_from_the_heartbeat_and_numbers_its_items_from_the_plans_item_1():
    assert firmware_of(C.MAV_AUTOPILOT_PX4) is PX4 and firmware_of(C.MAV_AUTOPILOT_ARDUPILOTMEGA) is ARDUPILOT
    assert (PX4.seq_offset, PX4.home_at_item0, PX4.partial_writes) == (1, False, False)
    assert (ARDUPILOT.seq_offset, ARDUPILOT.partial_writes) == (0, True)
    assert C.MAV_STATE_UNINIT in PX4.booting_states and C.MAV_STATE_UNINIT not in ARDUPILOT.booting_states


def test_modes_by_name_packed_main_and_sub_and_the_gcs_roles():
    assert PX4.mode_name("copter", 50593792) == "AUTO.LOITER"  # what a booted SITL vehicle says
    assert PX4.mode_number("copter", "auto.mission") == pack(4, 4) == 67371008
    assert PX4.mode_name("rover", pack(1)) == "MANUAL" and PX4.mode_name("copter", pack(3, 1)) == "POSCTL.ORBIT"
    # the GCS's (ArduPilot's) words are taken for the mode doing that job
    assert PX4.mode_number("copter", "AUTO") == pack(4, 4)
    assert PX4.mode_number("copter", "BRAKE") == PX4.mode_number("rover", "HOLD") == pack(4, 3)
    assert PX4.mode_number("copter", "RTL") == pack(4, 5) and PX4.mode_number("copter", "LAND") == pack(4, 6)
    assert PX4.mode_number("rover", "LAND") is None and PX4.mode_number("copter", "FLYAWAY") is None
    assert PX4.mode_role("copter", "AUTO.MISSION") == "AUTO" and PX4.mode_role("rover", "AUTO.LOITER") == "HOLD"
    assert PX4.mode_role("copter", "AUTO.LOITER") == "LOITER" and PX4.mode_role("copter", "OFFBOARD") == "OFFBOARD"
    # DO_SET_MODE takes main and sub mode apart on PX4, the whole number on ArduPilot
    assert PX4.set_mode_params(pack(4, 4)) == (1.0, 4.0, 4.0)
    assert ARDUPILOT.set_mode_params(3) == (1.0, 3.0, 0.0)
    assert [str(s) for s in PX4.start_steps("copter")] == ["mode AUTO.MISSION", "arm"]


def _item(command, frame=C.MAV_FRAME_GLOBAL_RELATIVE_ALT, params=(None, None, None, None), z=12.345):
    return MissionItem(
        seq=1,
        command=command,
        frame=frame,
        param1=params[0],
        param2=params[1],
        param3=params[2],
        param4=params[3],
        x=47.3977425,
        y=8.5455948,
        z=z,
    )


def test_stored_as_px4_sitl_read_items_back():
    # measured on PX4 SITL: frame 3 comes back 6, a loiter's NaNs 0, a timed loiter's yaw slot is a flag
    cases = [
        (_item(C.MAV_CMD_NAV_TAKEOFF, params=(0.0, None, None, None)), (0.0, 0.0, 0.0, None)),
        (_item(C.MAV_CMD_NAV_LOITER_UNLIM, params=(None, None, 0.0, None)), (0.0, 0.0, 0.0, None)),
        (
            _item(C.MAV_CMD_NAV_LOITER_TIME, params=(8.4, 0.0, 0.0, None)),
            (8.399999618530273, 0.0, 0.0, 0.0),
        ),
        (_item(C.MAV_CMD_NAV_WAYPOINT, params=(0.0, 0.0, 0.0, None)), (0.0, 0.0, 0.0, None)),
        (_item(C.MAV_CMD_NAV_LAND, params=(0.0, 0.0, 0.0, None), z=0.0), (0.0, 0.0, 0.0, None)),
    ]
    for sent, params in cases:
        kept = PX4.stored(PX4.on_wire(sent))
        assert kept.frame == C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
        got = (kept.param1, kept.param2, kept.param3, kept.param4)
        assert [None if p is None else p for p in got] == list(params), sent.command_name
        assert kept.z == pytest.approx(sent.z, abs=1e-6) and kept.wire_xy() == sent.wire_xy()
    absolute = PX4.stored(_item(C.MAV_CMD_NAV_WAYPOINT, frame=C.MAV_FRAME_GLOBAL, params=(0, 0, 0, 370.0)))
    assert absolute.frame == C.MAV_FRAME_GLOBAL_INT and absolute.param4 == pytest.approx(10.0, abs=1e-4)
    # a command without a position keeps what it was sent
    cam = _item(C.MAV_CMD_DO_DIGICAM_CONTROL, frame=C.MAV_FRAME_MISSION, params=(0.0, 0.0, 0.0, 0.0), z=0.0)
    assert differences(PX4, cam, PX4.stored(cam)) == []
    # a read-back that is not what PX4 keeps is seen
    moved = PX4.stored(_item(C.MAV_CMD_NAV_LOITER_TIME, params=(9.0, 0, 0, None)))
    assert differences(PX4, _item(C.MAV_CMD_NAV_LOITER_TIME, params=(8.4, 0, 0, None)), moved) == ["params"]


def test_on_wire_sends_zero_for_not_set_but_a_yaw():
    wp = PX4.on_wire(_item(C.MAV_CMD_NAV_WAYPOINT, params=(None, math.nan, None, None)))
    assert (wp.param1, wp.param2, wp.param3, wp.param4) == (0.0, 0.0, 0.0, None)
    act = PX4.on_wire(_item(C.MAV_CMD_DO_SET_ACTUATOR, frame=C.MAV_FRAME_MISSION, params=(1.0, None, None, None)))
    assert act.param4 == 0.0


def test_refusal_names_the_command_px4_has_not_and_what_it_has_instead():
    servo = _item(C.MAV_CMD_DO_SET_SERVO, frame=C.MAV_FRAME_MISSION, params=(9, 1900, None, None))
    assert PX4.refusal(servo) == "PX4 has no mission command DO_SET_SERVO (PX4 has DO_SET_ACTUATOR)"
    assert PX4.refusal(_item(C.MAV_CMD_NAV_WAYPOINT, frame=C.MAV_FRAME_GLOBAL_TERRAIN_ALT)).startswith(
        "PX4 takes no mission item in frame 10"
    )
    for ok in (
        _item(C.MAV_CMD_NAV_LOITER_UNLIM),
        _item(C.MAV_CMD_DO_DIGICAM_CONTROL, frame=C.MAV_FRAME_MISSION),
        _item(C.MAV_CMD_DO_SET_ACTUATOR, frame=C.MAV_FRAME_MISSION),
    ):
        assert PX4.refusal(ok) is None
    assert ARDUPILOT.refusal(servo) is None


FILE = """
mission: m
origin: {lat: 47.39, lon: 8.54, alt: 0}
map: {points: {base: [0, 0], ridge: [40, 50]}}
vehicles:
  q: {kind: copter, sysid: 1, link: "udpin://127.0.0.1:14550", start: base, services: {fly: 1, servo: 1}FW}
commands:
  servo: {command: DO_SET_SERVO, params: [9, 1900]}
tasks:
  t: {at: ridge, recipes: [{name: r, needs: {servo: 1}, duration: [5, 5]}]}
"""


def test_a_files_firmware_key_is_checked_and_a_px4_vehicle_gets_no_command_px4_has_not():
    assert parse_mission(FILE.replace("FW", ", firmware: ardupilot"), checks=CHECKS).vehicles["q"].firmware == (
        "ardupilot"
    )
    assert parse_mission(FILE.replace("FW", ""), checks=CHECKS).vehicles["q"].firmware is None
    with pytest.raises(ElaiaError, match=r"vehicles.q.firmware.*expected one of ardupilot, px4.*did you mean 'px4'"):
        parse_mission(FILE.replace("FW", ", firmware: px5"))
    with pytest.raises(
        ElaiaError,
        match=r"commands.servo.command.*PX4 has no mission command DO_SET_SERVO "
        r"\(PX4 has DO_SET_ACTUATOR\), and q \(firmware: px4\) offer 'servo'",
    ):
        parse_mission(FILE.replace("FW", ", firmware: px4"), checks=CHECKS)


def test_a_stated_firmware_must_agree_with_the_heartbeat():
    assert stated_mismatch(None, C.MAV_AUTOPILOT_PX4) is None
    assert stated_mismatch("px4", C.MAV_AUTOPILOT_PX4) is None
    assert stated_mismatch("px4", C.MAV_AUTOPILOT_ARDUPILOTMEGA) == (
        "the mission file says firmware px4, its HEARTBEAT says ArduPilot (MAV_AUTOPILOT 3): fix the file's "
        "`firmware:` or the link"
    )


def _decoded(msg, sysid: int = 1):
    """`msg` as the link receives it: packed by vehicle `sysid` and parsed back."""
    mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=1)
    return mavlink.MAVLink(None).parse_buffer(msg.pack(mav))[0]


def test_the_link_speaks_the_plans_numbers_to_a_px4_vehicle():
    from vehicles.link.link import Link
    from vehicles.link.mission_calls import _to_vehicle

    link = Link(lambda receiver: None)
    peer = ("127.0.0.1", 18570)
    link._receive(
        _decoded(mavlink.MAVLink_heartbeat_message(2, C.MAV_AUTOPILOT_PX4, 0, 50593792, 3, 3)),
        peer,
        0.0,
    )
    assert link.vehicles.firmware(1) is PX4 and link.registry.get(1).mode == "AUTO.LOITER"
    assert link.registry.get(1).role == "LOITER"
    # the vehicle's item 4 is the plan's 5; "no mission" (65535) stays so
    link._receive(_decoded(mavlink.MAVLink_mission_current_message(4, 12, 2)), peer, 0.1)
    assert (link.registry.get(1).current_seq, link.registry.get(1).mission_total) == (5, 13)
    reached = _decoded(mavlink.MAVLink_mission_item_reached_message(0))
    link._receive(reached, peer, 0.2)
    assert reached.seq == 1
    link._receive(_decoded(mavlink.MAVLink_mission_current_message(65535, 65535, 1)), peer, 0.3)
    assert link.registry.get(1).current_seq == 65535
    plan = [MissionItem(seq=i, command=C.MAV_CMD_NAV_WAYPOINT, x=47.39, y=8.54, z=5.0) for i in range(4)]
    assert [it.seq for it in _to_vehicle(plan, 1)] == [0, 1, 2] and _to_vehicle(plan, 0) is plan
    # verify compares the plan's items 1.. with what PX4 holds, read back in the plan's numbers
    held = [PX4.stored(PX4.on_wire(it)) for it in plan[1:]]
    assert link.mission.mismatch(1, plan, held) is None
    assert link.mission.mismatch(1, plan, held[:2]) == "vehicle 1 holds 2 items, 3 were uploaded"


def test_a_px4_vehicle_offering_a_service_whose_default_is_a_relay_is_told_at_load():
    text = (
        FILE.replace("FW", ", firmware: px4")
        .replace("servo: 1}", "marker: 1}")
        .replace("commands:\n  servo: {command: DO_SET_SERVO, params: [9, 1900]}\n", "")
        .replace("servo: 1", "marker: 1")
    )
    with pytest.raises(
        ElaiaError,
        match=r"vehicles.q.services.marker.*PX4 has no mission command DO_SET_RELAY "
        r"\(PX4 has DO_SET_ACTUATOR\), and 'marker' would use it by default",
    ):
        parse_mission(text, checks=CHECKS)
    with_command = text + "commands:\n  marker: {command: DO_SET_ACTUATOR, params: [1]}\n"
    assert parse_mission(with_command, checks=CHECKS).vehicles["q"].services == {
        "fly": 1,
        "marker": 1,
    }
