"""A refused upload, fed message by message as ArduPilot 4.7 SITL sends it: the refusing MISSION_ACK
first, its reason (a WARNING STATUSTEXT) just after; INFO chatter is never taken for the reason."""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from vehicles.firmware import ARDUPILOT, GENERIC
from vehicles.items import MissionItem
from vehicles.link import mission as proto
from vehicles.link.mission_calls import _store_not_up
from vehicles.link.protocol import Done, Failed, ProtocolTimeouts, Target

TARGET = Target(system=7, component=1)
TIMEOUTS = ProtocolTimeouts(item_timeout=0.25)


def items(n: int = 3) -> list[MissionItem]:
    return [
        MissionItem(seq=i, command=mavlink.MAV_CMD_NAV_WAYPOINT, x=43.565, y=1.474, z=10.0, ref=f"p:{i}")
        for i in range(n)
    ]


def ack(result: int):
    return mavlink.MAVLink_mission_ack_message(255, 190, result, 0)


def text(words: str, severity: int = mavlink.MAV_SEVERITY_WARNING):
    return mavlink.MAVLink_statustext_message(severity, words.encode())


def request(seq: int):
    return mavlink.MAVLink_mission_request_message(255, 190, seq, 0)


def failure(events) -> Failed:
    [f] = [e for e in events if isinstance(e, Failed | Done)]
    assert isinstance(f, Failed)
    return f


def test_the_reason_sent_just_after_the_refusal_is_in_the_message():
    op = proto.Upload(items(700), target=TARGET, timeouts=TIMEOUTS, firmware=ARDUPILOT)
    op.start(0.0)
    assert op.receive(ack(mavlink.MAV_MISSION_NO_SPACE), 0.01).events == ()  # waits for its words
    assert not op.end.finished
    f = failure(op.receive(text("Only 650 items are supported"), 0.02).events)
    assert f.result == "MAV_MISSION_NO_SPACE" and f.reason == "Only 650 items are supported"
    assert f.message == (
        "vehicle 7 rejected the mission: MAV_MISSION_NO_SPACE (mission items exceed storage "
        'space): "Only 650 items are supported"'
    )


def test_a_refusal_without_words_fails_after_the_item_timeout_naming_the_item_and_its_value():
    op = proto.Upload(items(), target=TARGET, timeouts=TIMEOUTS, firmware=GENERIC)
    op.start(0.0)
    op.receive(request(0), 0.01)
    op.receive(text("EKF3 IMU0 origin set", mavlink.MAV_SEVERITY_INFO), 0.015)  # chatter, not a reason
    op.receive(ack(mavlink.MAV_MISSION_INVALID_PARAM1), 0.02)
    assert op.tick(0.2).events == ()
    f = failure(op.tick(0.28).events)
    assert f.reason is None
    assert f.message == (
        "vehicle 7 rejected the mission at item 0 (NAV_WAYPOINT, serves p:0): MAV_MISSION_INVALID_PARAM1 (param1 = NaN)"
    )


def test_an_unsupported_command_is_said_so():
    cmd = [
        MissionItem(seq=0, command=mavlink.MAV_CMD_NAV_WAYPOINT),
        MissionItem(seq=1, command=mavlink.MAV_CMD_NAV_FOLLOW, param1=0, param2=0, param3=0, param4=0),
    ]
    op = proto.Upload(cmd, target=TARGET, timeouts=TIMEOUTS, firmware=ARDUPILOT)
    op.start(0.0)
    op.receive(request(0), 0.01)
    op.receive(request(1), 0.02)
    op.receive(ack(mavlink.MAV_MISSION_UNSUPPORTED), 0.03)
    f = failure(op.tick(0.5).events)
    assert (
        f.message == "vehicle 7 rejected the mission at item 1 (NAV_FOLLOW): MAV_MISSION_UNSUPPORTED "
        "(command is not supported)"
    )


def test_only_a_store_that_says_it_holds_no_item_yet_is_waited_for():
    assert _store_not_up("MAV_MISSION_NO_SPACE", "Only 0 items are supported")
    assert not _store_not_up("MAV_MISSION_NO_SPACE", "Only 650 items are supported")  # full: retrying won't help
    assert not _store_not_up("MAV_MISSION_NO_SPACE", None)
    assert not _store_not_up("MAV_MISSION_DENIED", None)
    assert not _store_not_up("MAV_MISSION_INVALID_PARAM1", "Only 0 items are supported")
