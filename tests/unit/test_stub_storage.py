"""What the stub keeps of an item, against values read back from ArduPilot 4.7 SITL (Copter and
Rover answer the same): refusals of NaN and inf params, unknown commands and frames, and the
packed struct's types (uint8, int8, uint16, int16, float, whole centimetres)."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_stub.item import Item
from sitl_stub.storage import store_fence, store_mission, store_rally
from sitl_stub.transport import Encoder, make_parser

M = mavlink
NAN, INF = float("nan"), float("inf")
LAT, LON = 435650000, 14740000


def stored(command, p=(0.0, 0.0, 0.0, 0.0), x=LAT, y=LON, z=10.0, frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
    got = store_mission(
        Item(seq=1, frame=frame, command=command, param1=p[0], param2=p[1], param3=p[2], param4=p[3], x=x, y=y, z=z)
    )
    if isinstance(got, int):
        return got
    # through real bytes: the tuple a download carries
    (m,) = make_parser(None).parse_buffer(Encoder(1, 1).encode(got.to_message(255, 190)))
    return (m.frame, m.current, m.autocontinue, m.param1, m.param2, m.param3, m.param4, m.x, m.y, m.z)


@pytest.mark.parametrize(
    "command",
    [
        M.MAV_CMD_NAV_WAYPOINT,
        M.MAV_CMD_NAV_LAND,
        M.MAV_CMD_NAV_TAKEOFF,
        M.MAV_CMD_NAV_VTOL_TAKEOFF,
        M.MAV_CMD_NAV_LOITER_UNLIM,
    ],
)
def test_nan_yaw_is_accepted_where_it_means_keep_the_heading(command):
    assert not isinstance(stored(command, (0, 0, 0, NAN)), int)
    for i in range(3):
        p = [0.0] * 4
        p[i] = NAN
        assert stored(command, tuple(p)) == M.MAV_MISSION_INVALID_PARAM1 + i


def test_nan_is_refused_elsewhere_and_inf_always():
    for command in (
        M.MAV_CMD_DO_CHANGE_SPEED,
        M.MAV_CMD_NAV_LOITER_TIME,
        M.MAV_CMD_CONDITION_DELAY,
        M.MAV_CMD_DO_DIGICAM_CONTROL,
        M.MAV_CMD_IMAGE_START_CAPTURE,
        M.MAV_CMD_NAV_DELAY,
    ):
        for i in range(4):
            p = [0.0] * 4
            p[i] = NAN
            assert stored(command, tuple(p)) == M.MAV_MISSION_INVALID_PARAM1 + i
    assert not isinstance(stored(M.MAV_CMD_NAV_VTOL_LAND, (0, 0, NAN, NAN)), int)  # param3 and 4
    for i in range(4):
        for bad in (INF, -INF):
            p = [0.0] * 4
            p[i] = bad
            assert stored(M.MAV_CMD_NAV_WAYPOINT, tuple(p)) == M.MAV_MISSION_INVALID_PARAM1 + i
    # the param check comes first, even for a command ArduPilot does not know
    assert stored(31000, (NAN, 0, 0, 0)) == M.MAV_MISSION_INVALID_PARAM1


def test_unknown_commands_frames_and_positions_are_refused():
    assert stored(31000) == M.MAV_MISSION_UNSUPPORTED
    assert stored(M.MAV_CMD_DO_SET_MODE) == M.MAV_MISSION_UNSUPPORTED
    assert stored(M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION) == M.MAV_MISSION_UNSUPPORTED
    assert stored(0) == stored(1) == M.MAV_MISSION_INVALID
    for frame in (1, 4, 7, 8, 9, 12, 21):
        assert stored(M.MAV_CMD_NAV_WAYPOINT, frame=frame) == M.MAV_MISSION_UNSUPPORTED_FRAME
    assert stored(M.MAV_CMD_NAV_WAYPOINT, x=910000000) == M.MAV_MISSION_INVALID_PARAM5_X
    assert stored(M.MAV_CMD_NAV_WAYPOINT, y=1810000000) == M.MAV_MISSION_INVALID_PARAM6_Y
    for z in (NAN, INF, 83000.0):
        assert stored(M.MAV_CMD_NAV_WAYPOINT, z=z) == M.MAV_MISSION_INVALID_PARAM7
    assert not isinstance(stored(M.MAV_CMD_NAV_WAYPOINT, z=82999.0), int)
    # a DO command keeps no position, so none of it is checked
    assert stored(M.MAV_CMD_DO_CHANGE_SPEED, x=910000000, z=NAN, frame=17) == (0, 0, 1, 0, 0, 0, 0, 0, 0, 0.0)


def test_located_commands_keep_an_altitude_frame_and_whole_centimetres():
    # frame as ArduPilot reads it back: INT frames lose _INT, MISSION is absolute, terrain is 10
    for sent, back in ((0, 0), (2, 0), (5, 0), (3, 3), (6, 3), (10, 10), (11, 10)):
        assert stored(M.MAV_CMD_NAV_WAYPOINT, frame=sent)[0] == back
    # z*100 in float arithmetic, truncated, read back as cm*0.01f (not cm/100: 15 of 70 measured differ)
    for z, back in (
        (12.345, 12.34000015258789),
        (-7.891, -7.889999866485596),
        (100.019, 100.00999450683594),
        (0.29, 0.28999999165534973),
        (1.005, 1.0),
    ):
        assert stored(M.MAV_CMD_NAV_WAYPOINT, z=z)[-1] == pytest.approx(back, abs=0, rel=1e-9)


# (command, sent param1..4, x, y) -> read back param1..4, x, y; each measured on 4.7 SITL
MEASURED = [
    (M.MAV_CMD_NAV_WAYPOINT, (1.5, 2.5, -3.5, 4.5), (1, 0, 0, 0)),
    (M.MAV_CMD_NAV_WAYPOINT, (-1.0, 255.9, 0, 0), (65535, 0, 0, 0)),
    (M.MAV_CMD_NAV_WAYPOINT, (70000.5, 0, 0, 0), (4464, 0, 0, 0)),
    (M.MAV_CMD_NAV_TAKEOFF, (300.7, -2.2, 70000.9, -0.5), (300, 0, 0, 0)),
    (M.MAV_CMD_NAV_LOITER_UNLIM, (1.5, 2.5, -3.5, 4.5), (0, 0, -3, 0)),
    (M.MAV_CMD_NAV_LOITER_UNLIM, (300.7, -2.2, 70000.9, -0.5), (0, 0, 4464, 0)),
    (M.MAV_CMD_NAV_LOITER_TIME, (1.5, 2.5, -3.5, 4.5), (1, 0, -1, 1)),
    (M.MAV_CMD_NAV_LOITER_TIME, (300.7, -2.2, 70000.9, -0.5), (300, 0, 1, 0)),
    (M.MAV_CMD_NAV_LOITER_TIME, (-1.0, 255.9, 0, 0), (65535, 0, 1, 0)),
    (M.MAV_CMD_NAV_LAND, (1.5, 2.5, -3.5, 4.5), (1, 0, 0, 1)),
    (M.MAV_CMD_NAV_LAND, (300.7, -2.2, 70000.9, -0.5), (300, 0, 0, -1)),
    (M.MAV_CMD_NAV_LAND, (0, 0, 0, 0), (0, 0, 0, 1)),
    (M.MAV_CMD_NAV_LOITER_TURNS, (1, 0, 1234, 1), (1, 0, 1230, 1)),
    (M.MAV_CMD_NAV_LOITER_TURNS, (0.3, 0, 10, 0), (0.296875, 0, 10, 0)),
    (M.MAV_CMD_NAV_LOITER_TURNS, (7, 0, 2560, 0), (7, 0, 2550, 0)),
    (M.MAV_CMD_NAV_DELAY, (1.5, 2.5, -3.5, 4.5), (1.5, 2, -3, 4)),
    (M.MAV_CMD_NAV_DELAY, (300.7, -2.2, 70000.9, -0.5), (300.70001220703125, -2, 112, 0)),
    (M.MAV_CMD_CONDITION_DELAY, (-1.0, 255.9, 0, 0), (-1.0, 0, 0, 0)),
    (M.MAV_CMD_DO_JUMP, (1.5, 2.5, -3.5, 4.5), (1, 2, 0, 0)),
    (M.MAV_CMD_DO_CHANGE_SPEED, (300.7, -2.2, 70000.9, -0.5), (44, -2.200000047683716, 70000.8984375, 0)),
    (M.MAV_CMD_DO_CHANGE_SPEED, (-1.0, 255.9, 0, 0), (255, 255.89999389648438, 0, 0)),
    (M.MAV_CMD_DO_SET_RELAY, (300.7, -2.2, 70000.9, -0.5), (44, 254, 0, 0)),
    (M.MAV_CMD_DO_SET_SERVO, (300.7, -2.2, 70000.9, -0.5), (44, 65534, 0, 0)),
    (M.MAV_CMD_DO_DIGICAM_CONTROL, (1.5, 2.5, -3.5, 4.5), (1, 2, -3, 4)),
    (M.MAV_CMD_DO_DIGICAM_CONTROL, (300.7, -2.2, 70000.9, -0.5), (44, 254, 112, 0)),
    (M.MAV_CMD_IMAGE_START_CAPTURE, (1.5, 2.5, -3.5, 4.5), (1, 2.5, 65533, 4)),
    (M.MAV_CMD_IMAGE_START_CAPTURE, (300.7, -2.2, 70000.9, -0.5), (44, -2.200000047683716, 4464, 0)),
    (M.MAV_CMD_NAV_RETURN_TO_LAUNCH, (1.5, 2.5, -3.5, 4.5), (0, 0, 0, 0)),
    (M.MAV_CMD_NAV_PAYLOAD_PLACE, (655.35, 0, 0, 0), (655.3399658203125, 0, 0, 0)),
    (M.MAV_CMD_DO_ENGINE_CONTROL, (1.5, 2.5, -3.5, 4.5), (1, 1, 651.8599853515625, 0)),
]


@pytest.mark.parametrize(("command", "sent", "back"), MEASURED)
def test_params_read_back_as_the_packed_struct_keeps_them(command, sent, back):
    got = stored(command, sent)
    assert got[3:7] == pytest.approx(back, abs=0, rel=1e-9), (command, sent)
    assert got[1:3] == (0, 1)  # current 0, autocontinue 1, whatever was sent


def test_do_commands_read_back_frame_0_and_no_position_but_the_camera_keeps_bytes():
    assert stored(M.MAV_CMD_DO_CHANGE_SPEED, (1, 5, 0, 0), frame=6) == (0, 0, 1, 1, 5, 0, 0, 0, 0, 0.0)
    # DIGICAM_CONTROL keeps shooting_cmd (x) and cmd_id (y) as uint8, no z
    for (x, y), back in (((1, 0), (1, 0)), ((256, -1), (0, 255)), ((-2, 511), (254, 255)), ((LAT, LON), (208, 32))):
        assert stored(M.MAV_CMD_DO_DIGICAM_CONTROL, x=x, y=y, z=7.7)[7:] == (*back, 0.0)
    assert stored(M.MAV_CMD_DO_MOUNT_CONTROL, (1, 2, 3, 4), z=9.0)[-1] == 2.0  # the mount mode comes back


def test_fence_and_rally_items_as_ac_polyfence_and_ap_rally_keep_them():
    vertex = Item(
        seq=0,
        frame=6,
        command=M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
        param1=4,
        param2=2.5,
        x=LAT,
        y=LON,
        z=12.3,
        mission_type=1,
    )
    kept = store_fence(vertex)
    assert (kept.frame, kept.param1, kept.param2, kept.z, kept.autocontinue) == (0, 4.0, 0.0, 0.0, 0)
    circle = store_fence(
        Item(seq=0, frame=0, command=M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, param1=300.9, x=LAT, y=LON, mission_type=1)
    )
    assert circle.param1 == pytest.approx(300.8999938964844, abs=0, rel=1e-9)
    assert store_fence(Item(seq=0, frame=3, command=16, mission_type=1)) == M.MAV_MISSION_UNSUPPORTED
    assert store_fence(Item(seq=0, frame=2, command=5003, param1=10, mission_type=1)) == M.MAV_MISSION_UNSUPPORTED_FRAME
    for (z, frame), back in (
        ((12.7, 3), (12.0, 3)),
        ((-3.7, 6), (-3.0, 3)),
        ((5.5, 5), (5.0, 0)),
        ((7.0, 11), (7.0, 10)),
    ):
        point = store_rally(
            Item(seq=0, frame=frame, command=M.MAV_CMD_NAV_RALLY_POINT, param1=1, x=LAT, y=LON, z=z, mission_type=2)
        )
        assert (point.z, point.frame, point.param1, point.autocontinue) == (*back, 0.0, 0)
    for z in (32767.9, -32768.5, 40000.5, math.nan):
        assert (
            store_rally(Item(seq=0, frame=3, command=5100, x=LAT, y=LON, z=z, mission_type=2))
            == M.MAV_MISSION_INVALID_PARAM7
        )
