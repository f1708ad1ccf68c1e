"""The text item table (`gcs upload --dry-run`, `gcs project`): a located command shows lat/lon/alt, one
without a position its param5..7 after a `|`; "not set" reads `-`."""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.itemtable import format_items, frame_name, located
from vehicles.items import MissionItem

ITEMS = (
    MissionItem(
        seq=0,
        command=mavlink.MAV_CMD_NAV_WAYPOINT,
        frame=mavlink.MAV_FRAME_GLOBAL,
        x=43.565,
        y=1.474,
        z=150.0,
        ref="home",
    ),
    MissionItem(
        seq=1,
        command=mavlink.MAV_CMD_NAV_LOITER_TIME,
        param1=20.0,
        param4=None,
        x=43.5687729,
        y=1.4770994,
        z=30.0,
        ref="p:scout",
    ),
    MissionItem(
        seq=2,
        command=mavlink.MAV_CMD_DO_DIGICAM_CONTROL,
        frame=mavlink.MAV_FRAME_MISSION,
        param1=0.0,
        param2=0.0,
        param3=0.0,
        param4=0.0,
        x=1.0,
        ref="p:scout",
    ),
    MissionItem(seq=3, command=mavlink.MAV_CMD_DO_SET_RELAY, frame=mavlink.MAV_FRAME_MISSION, param1=0.0, param2=1.0),
)


def test_positions_and_param5_to_7():
    lines = format_items(ITEMS, current=1).splitlines()
    assert lines[0].split() == ["seq", "command", "params", "lat", "lon", "alt", "serves"]
    assert lines[1].split() == ["0", "NAV_WAYPOINT", "-", "-", "-", "-", "43.5650000", "1.4740000", "150", "home"]
    assert lines[2].split() == [
        ">",
        "1",
        "NAV_LOITER_TIME",
        "20",
        "-",
        "-",
        "-",
        "43.5687729",
        "1.4770994",
        "30",
        "p:scout",
    ]
    assert lines[3].split() == ["2", "DO_DIGICAM_CONTROL", "0", "0", "0", "0", "|", "1", "0", "0", "p:scout"]
    assert lines[4].split() == ["3", "DO_SET_RELAY", "0", "1", "-", "-"]  # nothing in x, y, z: nothing after |
    assert [located(it) for it in ITEMS] == [True, True, False, False]


def test_frame_words():
    assert [frame_name(it.frame) for it in ITEMS] == ["amsl", "rel", "mission", "mission"]
    assert frame_name(99) == "99"
