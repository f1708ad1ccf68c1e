"""`ARDUPILOT.stored`: what a download returns, pinned to values read back from ArduPilot 4.7 SITL
(tests/sitl/test_link_ardupilot.py checks the same model against the real binaries)."""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from vehicles.firmware import ARDUPILOT
from vehicles.items import MissionItem, wire_differences

C = mavlink
FENCE, RALLY = C.MAV_MISSION_TYPE_FENCE, C.MAV_MISSION_TYPE_RALLY


def kept(item: MissionItem) -> MissionItem:
    return ARDUPILOT.stored(ARDUPILOT.on_wire(item))


def same(a: MissionItem, b: MissionItem) -> bool:
    return wire_differences(a, b) == []


def test_a_mission_item_keeps_whole_centimetres_and_whole_loiter_seconds():
    got = kept(
        MissionItem(
            seq=1,
            command=C.MAV_CMD_NAV_LOITER_TIME,
            frame=C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            param1=12.75,
            param3=-10.0,
            x=43.565,
            y=1.474,
            z=12.345,
        )
    )
    assert same(
        got,
        MissionItem(
            seq=1,
            command=C.MAV_CMD_NAV_LOITER_TIME,
            frame=C.MAV_FRAME_GLOBAL_RELATIVE_ALT,
            param1=12.0,
            param2=0.0,
            param3=-1.0,
            param4=0.0,
            x=43.565,
            y=1.474,
            z=12.34,
        ),
    )


def test_a_located_item_in_the_mission_frame_keeps_its_raw_x_y_as_lat_lon():
    got = kept(
        MissionItem(
            seq=1,
            command=C.MAV_CMD_NAV_WAYPOINT,
            frame=C.MAV_FRAME_MISSION,
            param1=1.0,
            x=435651234.0,
            y=14741234.0,
            z=12.5,
        )
    )
    assert same(
        got,
        MissionItem(
            seq=1,
            command=C.MAV_CMD_NAV_WAYPOINT,
            frame=C.MAV_FRAME_GLOBAL,
            param1=1.0,
            param2=0.0,
            param3=0.0,
            param4=0.0,
            x=43.5651234,
            y=1.4741234,
            z=12.5,
        ),
    )


def test_a_fence_keeps_position_and_param1_only_in_frame_0_with_autocontinue_0():
    vertex = MissionItem(
        seq=0,
        command=C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
        frame=C.MAV_FRAME_GLOBAL_RELATIVE_ALT,
        param1=4,
        param2=2.5,
        param3=-1.5,
        param4=7.25,
        x=43.566,
        y=1.4727654322,
        z=12.345,
        mission_type=FENCE,
    )
    assert same(
        kept(vertex),
        MissionItem(
            seq=0,
            command=vertex.command,
            frame=C.MAV_FRAME_GLOBAL,
            param1=4.0,
            param2=0.0,
            param3=0.0,
            param4=0.0,
            x=43.566,
            y=1.4727654,
            z=0.0,
            autocontinue=0,
            mission_type=FENCE,
        ),
    )
    circle = MissionItem(
        seq=1,
        command=C.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
        frame=C.MAV_FRAME_GLOBAL,
        param1=25.7,
        param2=1,
        x=43.565,
        y=1.474,
        z=-4.5,
        mission_type=FENCE,
    )
    assert kept(circle).param1 == 25.700000762939453 and kept(circle).autocontinue == 0
    back = MissionItem(
        seq=2,
        command=C.MAV_CMD_NAV_FENCE_RETURN_POINT,
        frame=C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        param1=1,
        x=43.5651,
        y=1.4741,
        z=33.33,
        mission_type=FENCE,
    )
    assert (kept(back).param1, kept(back).frame, kept(back).z) == (0.0, C.MAV_FRAME_GLOBAL, 0.0)


def test_a_rally_point_keeps_its_altitude_frame_and_whole_metres():
    def rally(frame: int, z: float) -> MissionItem:
        return kept(
            MissionItem(
                seq=0,
                command=C.MAV_CMD_NAV_RALLY_POINT,
                frame=frame,
                param1=1.5,
                x=43.5655,
                y=1.4735,
                z=z,
                mission_type=RALLY,
            )
        )

    assert (rally(C.MAV_FRAME_GLOBAL_RELATIVE_ALT, 25.678).z, rally(C.MAV_FRAME_GLOBAL, -3.21).z) == (25.0, -3.0)
    assert rally(C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 1).frame == C.MAV_FRAME_GLOBAL_RELATIVE_ALT
    assert rally(C.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT, 1).frame == C.MAV_FRAME_GLOBAL_TERRAIN_ALT
    assert rally(C.MAV_FRAME_GLOBAL_INT, 1).frame == C.MAV_FRAME_GLOBAL
    p = rally(C.MAV_FRAME_GLOBAL_RELATIVE_ALT, 40)
    assert (p.param1, p.param4, p.autocontinue, p.x, p.y) == (0.0, 0.0, 0, 43.5655, 1.4735)
