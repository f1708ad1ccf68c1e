"""What the console makes of a vehicle's telemetry and messages, without Textual: fleet-row figures, vehicle
messages dated on the mission clock, tracks, and the map's scale bar, north, homes and tracks."""

from __future__ import annotations

from dataclasses import replace

import pytest

from gcs.console.fleet_table import cells, columns_for
from gcs.console.map_view import draw_map, scale_bar
from gcs.console.model import (
    MESSAGES_KEPT,
    TRACK_STEP,
    VehicleMessage,
    VehicleRow,
    initial_state,
    vehicle_messages,
)
from missions.loader import load_mission
from vehicles.geo import to_latlon
from vehicles.link.registry import Gps, Home, Position, StatusText, VehicleState

PAPER = "missions/examples/paper.yaml"


@pytest.fixture(scope="module")
def mission(repo_root):
    return load_mission(repo_root / PAPER)


@pytest.fixture(scope="module")
def repo_root():
    from pathlib import Path

    return Path(__file__).resolve().parents[2]


def state_at(mission, east: float, north: float, **kw) -> VehicleState:
    o = mission.origin
    lat, lon = to_latlon(o.lat, o.lon, east, north)
    return VehicleState(
        sysid=1,
        compid=1,
        kind="copter",
        mav_type=2,
        autopilot=3,
        custom_mode=3,
        mode="AUTO",
        armed=True,
        system_status=4,
        last_heartbeat=10.0,
        first_seen=0.0,
        position=Position(lat=lat, lon=lon, alt=180.0, relative_alt=30.0, heading=90.0, time=10.0, ground_speed=7.25),
        **kw,
    )


def test_a_fleet_row_carries_altitude_speed_gps_and_the_distance_home(mission):
    o = mission.origin
    hlat, hlon = to_latlon(o.lat, o.lon, 100, 0)
    st = state_at(
        mission,
        400,
        400,
        gps=Gps(fix_type=3, satellites=12, hdop=0.7, time=10.0),
        home=Home(lat=hlat, lon=hlon, alt=150.0, time=1.0),
    )
    row = VehicleRow.from_state(mission, "a", st, link_now=10.5)
    assert (row.altitude, row.ground_speed, row.gps_fix, row.satellites) == (30.0, 7.25, "3D", 12)
    assert row.home_distance == pytest.approx(500.0, abs=0.1) and row.home == pytest.approx((100.0, 0.0), abs=0.01)
    shown = cells(row)
    assert (shown["alt m"], shown["speed"], shown["gps"].plain, shown["home m"]) == ("30", "7.2", "3D 12", "500")
    far = cells(replace(row, home_distance=12_345.0, altitude=4.25, gps_fix="RTK fixed", satellites=None))
    assert (far["home m"], far["alt m"], far["gps"].plain) == ("12k", "4.2", "RTKfix")
    assert cells(replace(row, home_distance=1_234.0))["home m"] == "1.2k"


def test_a_vehicle_not_heard_or_without_a_fix_shows_dashes_not_zeros(mission):
    row = VehicleRow.planned(mission, "c")
    shown = cells(row)
    assert [shown[c] if isinstance(shown[c], str) else shown[c].plain for c in ("alt m", "speed", "gps", "home m")] == [
        "—"
    ] * 4
    st = replace(
        state_at(mission, 0, 0), position=Position(lat=0.0, lon=0.0, alt=0.0, relative_alt=0.0, heading=None, time=1.0)
    )
    row = VehicleRow.from_state(mission, "c", st, link_now=2.0)
    assert row.position is None and row.altitude is None and row.home_distance is None  # 0, 0 is no position


def test_narrow_tables_keep_what_the_operator_reads_first():
    assert columns_for(80)[:4] == ("vehicle", "mode", "armed", "batt")
    assert {"alt m", "speed", "gps", "home m", "heartbeat", "item"} <= set(columns_for(80))
    assert "link" not in columns_for(100) and "sys" in columns_for(100)
    assert columns_for(120)[-1] == "link"


def test_messages_are_named_by_vehicle_and_dated_on_the_wall_and_mission_clocks():
    texts = (
        StatusText(number=0, sysid=2, compid=1, severity=2, text="PreArm: Need Position Estimate", time=95.0),
        StatusText(number=1, sysid=9, compid=1, severity=6, text="Reached command #3", time=99.0),
    )
    before, running = (
        vehicle_messages(texts, {2: "b"}, link_now=100.0, wall_now=1_000_000.0, mission_now=now, time_scale=4.0)
        for now in (None, 60.0)
    )
    assert [(m.vehicle, m.severity, m.level, m.time) for m in before] == [
        ("b", "CRITICAL", "error", None),
        ("sys 9", "INFO", "info", None),
    ]
    assert [m.time for m in running] == [40.0, 56.0]  # 5 and 1 wall seconds ago, at 4 mission seconds each
    assert all(len(m.clock) == 8 and m.clock.count(":") == 2 for m in running)


def test_messages_go_to_the_pane_and_the_log_and_the_pane_keeps_the_last_ones(mission):
    s = initial_state(mission)
    assert s.heard(()) is s
    warn = VehicleMessage(vehicle="d", severity="WARNING", text="GPS 1: not healthy", time=12.0)
    s = s.heard([warn])
    assert s.messages == (warn,)
    assert (s.events[-1].kind, s.events[-1].text, s.events[-1].severity, s.events[-1].time) == (
        "vehicle",
        "d WARNING: GPS 1: not healthy",
        "warning",
        12.0,
    )
    many = [
        VehicleMessage(vehicle="a", severity="NOTICE" if i % 2 else "INFO", text=f"m{i}")
        for i in range(MESSAGES_KEPT + 3)
    ]
    s = s.heard(many)
    assert len(s.messages) == MESSAGES_KEPT and s.messages[-1].text == f"m{MESSAGES_KEPT + 2}"
    # the log keeps every one of NOTICE or worse; INFO and DEBUG are for the Messages tab only
    assert [e.text for e in s.events[1:]] == [f"a NOTICE: m{i}" for i in range(1, MESSAGES_KEPT + 3, 2)]


def test_tracks_grow_with_live_positions_that_moved(mission):
    s = initial_state(mission)
    row = VehicleRow.planned(mission, "a")
    for pos in ((0.0, 0.0), (0.5, 0.5), (0.0, TRACK_STEP + 0.1), (10.0, 10.0)):
        s = s.with_vehicles((replace(row, position=pos), VehicleRow.planned(mission, "b")))
    assert s.tracks == {"a": ((0.0, 0.0), (0.0, TRACK_STEP + 0.1), (10.0, 10.0))}
    assert s.vehicle("a").position == (10.0, 10.0)


def test_scale_bar_is_a_round_distance_at_the_maps_scale():
    assert scale_bar(10.0, 30) == "├" + "─" * 20 + "┤ 200 m"  # 20 columns of 10 m
    assert scale_bar(250.0, 30) == "├" + "─" * 20 + "┤ 5 km"
    assert scale_bar(10.0, 5) == ""  # no room: no bar rather than a wrong one


def test_the_map_shows_north_the_scale_homes_and_tracks(mission):
    s = initial_state(mission)
    away = {"a": (250.0, 420.0), "b": (600.0, 300.0), "c": (300.0, 50.0), "d": (420.0, 260.0)}  # none at base
    rows = tuple(replace(VehicleRow.planned(mission, n), position=away[n], home=(0.0, 0.0)) for n in mission.vehicles)
    s = replace(s, vehicles=rows, tracks={"c": ((0.0, 0.0), (150.0, 25.0), (300.0, 50.0))})
    lines = draw_map(s, 100, 16).plain.splitlines()
    assert len(lines) == 16 and lines[0].endswith("↑N")
    assert "⌂ base" in "\n".join(lines)  # home at the base point, named
    assert sum(line.count("•") for line in lines) >= 10  # the track, base to ford
    assert lines[-1].startswith("├") and " m " in lines[-1] and "• track" in lines[-1] and "⌂ home" in lines[-1]
    narrow = draw_map(s, 80, 16).plain.splitlines()
    assert narrow[-2].startswith("├") and narrow[-1].startswith("o point")  # the legend on a line of its own


def test_a_text_a_vehicle_repeats_is_shown_once_per_window_with_the_count(mission):
    from gcs.console.model import REPEAT_S

    def spam(at: float, vehicle: str = "c", text: str = "Field Elevation Set: 0m") -> VehicleMessage:
        return VehicleMessage(vehicle=vehicle, severity="WARNING", text=text, at=at, clock=f"t{at:g}")

    s = initial_state(mission).heard([spam(0.0), spam(1.0), spam(2.0), spam(2.0, vehicle="d")])
    s = s.heard([spam(3.0, text="Reached command #3"), spam(REPEAT_S - 0.5)])
    assert [(m.vehicle, m.text) for m in s.messages] == [
        ("c", "Field Elevation Set: 0m"),
        ("d", "Field Elevation Set: 0m"),
        ("c", "Reached command #3"),
    ]
    s = s.heard([spam(REPEAT_S + 0.5)])
    last = s.messages[-1]
    assert last.repeats == 3 and last.shown == "Field Elevation Set: 0m  (+3 more since t0)"
    assert s.events[-1].text == "c WARNING: Field Elevation Set: 0m  (+3 more since t0)"
    s = s.heard([spam(3 * REPEAT_S)])  # a long quiet spell: shown again, nothing counted
    assert s.messages[-1].repeats == 0 and s.messages[-1].shown == "Field Elevation Set: 0m"
