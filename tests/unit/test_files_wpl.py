"""QGC WPL 110 `.waypoints`: written as Mission Planner/MAVProxy do, read back by pymavlink's mavwp."""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink import mavwp

from vehicles.files import ItemsFileError, dumps_wpl, loads_wpl, read_wpl, write_wpl
from vehicles.files.wpl import as_written
from vehicles.items import MissionItem, equal_on_wire

MISSION = [
    MissionItem(
        seq=0,
        current=1,
        frame=0,
        command=16,
        param1=0.0,
        param2=0.0,
        param3=0.0,
        param4=0.0,
        x=43.5650000,
        y=1.4740000,
        z=150.0,
    ),
    MissionItem(seq=1, command=22, param1=0.0, x=43.5650123, y=1.4740456, z=30.0, ref="takeoff"),
    MissionItem(seq=2, command=16, param1=2.5, x=43.5661234, y=1.4759876, z=30.0),
    MissionItem(seq=3, command=19, param1=45.0, x=43.5661234, y=1.4759876, z=30.0),
    MissionItem(seq=4, command=203, frame=2),  # DO_DIGICAM_CONTROL, every param unset
    MissionItem(seq=5, command=20),
]


def test_text_is_tab_separated_with_the_header():
    text = dumps_wpl(MISSION)
    lines = text.splitlines()
    assert lines[0] == "QGC WPL 110" and len(lines) == 7
    assert lines[1].split("\t") == [
        "0",
        "1",
        "0",
        "16",
        "0.000000",
        "0.000000",
        "0.000000",
        "0.000000",
        "43.56500000",
        "1.47400000",
        "150.000000",
        "1",
    ]
    # unset params are 0: Mission Planner refuses a line holding nan, ArduPilot a NaN param
    assert lines[5].split("\t")[4:8] == ["0.000000"] * 4
    assert "nan" not in text


def test_pymavlink_mavwp_reads_our_file_back_equal(tmp_path):
    path = write_wpl(tmp_path / "a.waypoints", MISSION)
    loader = mavwp.MAVWPLoader()
    assert loader.load(str(path)) == len(MISSION)
    theirs = [MissionItem.from_wire(loader.wp(i)) for i in range(loader.count())]
    assert all(equal_on_wire(as_written(a), b) for a, b in zip(MISSION, theirs, strict=True))


def test_we_read_what_mavwp_writes(tmp_path):
    loader = mavwp.MAVWPLoader()
    for it in MISSION:
        msg = it.to_wire(1, 1)
        loader.add(type("W", (), {**{f: getattr(msg, f) for f in msg.fieldnames}, "x": it.x, "y": it.y})())
    loader.save(str(tmp_path / "b.waypoints"))
    ours = read_wpl(tmp_path / "b.waypoints")
    # mavwp writes 6 decimals: 0.1 m, coarser than the wire, so compare at that precision
    for a, b in zip(MISSION, ours, strict=True):
        assert (a.command, a.frame, a.seq) == (b.command, b.frame, b.seq)
        assert abs(a.x - b.x) < 1e-6 and abs(a.y - b.y) < 1e-6


coords = st.floats(min_value=-89.9, max_value=89.9)
param = st.one_of(st.none(), st.floats(min_value=-1e4, max_value=1e4, allow_nan=False))


@settings(max_examples=60, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    st.lists(
        st.tuples(
            st.sampled_from([16, 17, 19, 21, 22, 178, 183]),
            coords,
            coords,
            param,
            param,
            st.floats(min_value=-100, max_value=3000),
        ),
        min_size=1,
        max_size=30,
    )
)
def test_round_trip_is_equal_on_wire(rows):
    items = [
        MissionItem(seq=i, command=c, x=x, y=y, param1=p1, param4=p4, z=z)
        for i, (c, x, y, p1, p4, z) in enumerate(rows)
    ]
    back = loads_wpl(dumps_wpl(items))
    assert all(equal_on_wire(as_written(a), b) for a, b in zip(items, back, strict=True))


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "expected the header 'QGC WPL 110'"),
        ("QGC WPL 100\n", "expected the header"),
        ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t1\t2\t3\n", ":2: expected 12 tab-separated values, got 11"),
        ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\tx\t2\t3\t1\n", ":2: x (latitude) must be a number, got 'x'"),
        ("QGC WPL 110\n1\t1\t0\t16\t0\t0\t0\t0\t1\t2\t3\t1\n", ":2: items must be numbered from 0"),
    ],
)
def test_bad_files_name_the_line(text, message):
    with pytest.raises(ItemsFileError, match=message.replace("(", r"\(").replace(")", r"\)")):
        loads_wpl(text, "m.waypoints")


def test_nan_written_by_another_tool_reads_as_unset():
    (item,) = loads_wpl("QGC WPL 110\n0\t1\t0\t16\tnan\t0\t0\tnan\t43.5\t1.4\t150\t1\n")
    assert item.param1 is None and item.param4 is None and item.param2 == 0.0


def test_mission_planner_home_line_with_command_0_is_a_waypoint():
    (home,) = loads_wpl("QGC WPL 110\n0\t1\t0\t0\t0\t0\t0\t0\t43.5\t1.4\t150\t1\n")
    assert home.command == 16 and home.current == 1


def test_unreadable_file_is_a_clear_error(tmp_path):
    with pytest.raises(ItemsFileError, match="cannot read"):
        read_wpl(tmp_path / "nope.waypoints")
