"""MissionItem: wire conversion to MISSION_ITEM_INT and comparison at wire precision."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from vehicles.items import MissionItem, equal_on_wire, wire_differences
from vehicles.link.codec import Decoder, Encoder

params = st.one_of(st.none(), st.floats(min_value=-1e6, max_value=1e6, allow_nan=False))
items = st.builds(
    MissionItem,
    seq=st.integers(0, 65535),
    command=st.sampled_from([16, 17, 19, 21, 22, 203, 181]),
    frame=st.sampled_from([0, 3, 6, 10, 2]),
    param1=params,
    param2=params,
    param3=params,
    param4=params,
    x=st.floats(min_value=-90, max_value=90),
    y=st.floats(min_value=-180, max_value=180),
    z=st.floats(min_value=-1000, max_value=10000),
    autocontinue=st.sampled_from([0, 1]),
)


def through_the_wire(item: MissionItem) -> MissionItem:
    frame = Encoder().encode(item.to_wire(1, 1))
    (msg,) = Decoder().feed(frame)
    return MissionItem.from_wire(msg)


@given(items)
def test_every_item_survives_real_frames_equal_on_wire(item):
    back = through_the_wire(item)
    assert equal_on_wire(item, back)
    for name in ("param1", "param2", "param3", "param4"):
        assert (getattr(item, name) is None) == (getattr(back, name) is None)
    if item.frame in (0, 3, 6, 10):
        assert abs(back.x - item.x) <= 0.5e-7 + 1e-12 and abs(back.y - item.y) <= 0.5e-7 + 1e-12


def test_nan_is_none_and_lat_lon_are_int32_1e7():
    item = MissionItem(seq=3, command=mavlink.MAV_CMD_NAV_WAYPOINT, x=43.5650001, y=-1.4740004, z=25.0)
    wire = item.to_wire(1, 1)
    assert (wire.x, wire.y) == (435650001, -14740004)
    assert math.isnan(wire.param4) and wire.mission_type == 0
    assert through_the_wire(item).param4 is None
    assert MissionItem(seq=0, command=16, frame=mavlink.MAV_FRAME_MISSION, x=7.0).wire_xy() == (7, 0)
    assert MissionItem(seq=0, command=16, frame=mavlink.MAV_FRAME_LOCAL_NED, x=1.5).wire_xy() == (15000, 0)


def test_differences_are_named_and_ref_or_current_do_not_count():
    a = MissionItem(seq=1, command=16, x=43.0, y=1.0, z=10.0, ref="t3")
    assert equal_on_wire(a, MissionItem(seq=1, command=16, x=43.00000001, y=1.0, z=10.0, current=1))
    b = MissionItem(seq=1, command=17, x=43.001, y=1.0, z=10.0, param1=0.0)
    assert wire_differences(a, b) == ["command", "params", "x/y"]
    assert not equal_on_wire(a, b)


def test_positions_out_of_int32_range_are_refused():
    with pytest.raises(ValueError, match="does not fit"):
        MissionItem(seq=0, command=16, x=500.0).to_wire(1, 1)
    with pytest.raises(ValueError, match="finite"):
        MissionItem(seq=0, command=16, x=math.inf).to_wire(1, 1)


def test_legacy_float_mission_item_is_read_too():
    msg = mavlink.MAVLink_mission_item_message(255, 190, 2, 3, 16, 0, 1, 0, 0, 0, math.nan, 43.5, 1.47, 30.0, 0)
    item = MissionItem.from_wire(msg)
    assert (item.x, item.y, item.z, item.param4) == (43.5, pytest.approx(1.47), 30.0, None)
