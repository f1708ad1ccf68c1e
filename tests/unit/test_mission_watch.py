"""Missions another GCS changes, seen in the traffic forwarded to and from it (`vehicles.link.mission_watch`)."""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as C

from vehicles.link.codec import Decoder, Encoder
from vehicles.link.mission_watch import MissionWatch


def wire(msg, sysid: int):
    """`msg` as it arrives from `sysid` (encoded and decoded: the source is in the frame)."""
    return Decoder().feed(Encoder(sysid=sysid, compid=190 if sysid > 200 else 1).encode(msg))[0]


def test_an_upload_is_begun_then_written_only_when_the_vehicle_accepts_it():
    w = MissionWatch()
    begun = w.from_other(wire(C.MAVLink_mission_count_message(1, 1, 4, C.MAV_MISSION_TYPE_MISSION), 250))
    assert [(c.sysid, c.by, c.written) for c in begun] == [(1, 250, False)]
    item = C.MAVLink_mission_item_int_message(1, 1, 0, 6, 16, 0, 1, 0, 0, 0, 0, 0, 0, 10, 0)
    assert w.from_other(wire(item, 250)) == []  # an item of that upload: nothing new
    # our own upload's ack (to 255) says nothing of theirs
    assert w.from_vehicle(wire(C.MAVLink_mission_ack_message(255, 190, 0, 0), 1)) == []
    done = w.from_vehicle(wire(C.MAVLink_mission_ack_message(250, 190, C.MAV_MISSION_ACCEPTED, 0), 1))
    assert [(c.what, c.written) for c in done] == [("4 items written (MISSION_ACK accepted)", True)]
    w.from_other(wire(C.MAVLink_mission_count_message(1, 1, 2, 0), 250))
    refused = C.MAVLink_mission_ack_message(250, 190, C.MAV_MISSION_NO_SPACE, 0)
    assert w.from_vehicle(wire(refused, 1)) == []  # refused: what is on board did not change


def test_fences_are_not_the_mission_and_clear_and_current_are():
    w = MissionWatch()
    assert w.from_other(wire(C.MAVLink_mission_count_message(1, 1, 4, C.MAV_MISSION_TYPE_FENCE), 250)) == []
    cleared = w.from_other(wire(C.MAVLink_mission_clear_all_message(2, 1, 0), 250))
    assert [(c.sysid, c.what, c.written) for c in cleared] == [(2, "MISSION_CLEAR_ALL", True)]
    jump = C.MAVLink_command_long_message(2, 1, C.MAV_CMD_DO_SET_MISSION_CURRENT, 0, 5, 0, 0, 0, 0, 0, 0)
    assert [c.what for c in w.from_other(wire(jump, 250))] == ["MAV_CMD_DO_SET_MISSION_CURRENT (param1 5)"]
    assert w.from_other(wire(C.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3), 250)) == []
