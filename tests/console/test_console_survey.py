"""The console on a mission with survey areas: the map draws each area's outline and holes, each vehicle's
lanes in its colour and the photos taken; the timeline shows each survey task over its pieces (T#k); a
mission without areas keeps the map and timeline it had. Photos come from CAMERA_FEEDBACK / CAMERA_TRIGGER."""

from __future__ import annotations

from dataclasses import replace

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.console.app import ConsoleApp
from gcs.console.map_view import AREA, HOLE, LANES, PHOTO, draw_map
from gcs.console.model import PHOTOS_KEPT, initial_state
from gcs.console.photos import photo_spot
from gcs.console.plan_only import PlanOnlyBackend
from gcs.console.survey_layers import PALETTE, lane_char, piece_points, survey_layers, survey_spans
from gcs.console.timeline import SURVEY_ROW, draw_timeline
from missions import load_mission
from missions.planner import PlannerConfig
from tests.conftest import EXAMPLES
from tests.console.console_helpers import app_until, check_snapshot, fixed_state, screen_text
from vehicles.geo import to_latlon
from vehicles.link.registry import Position, VehicleState

SURVEY = EXAMPLES / "survey.yaml"
CONFIG = PlannerConfig(workers=1, seed=0, time_limit=20)


@pytest.fixture(scope="module")
def planned():
    """The survey example as `p` plans it in the console (offline)."""
    from missions.planner import plan

    mission = load_mission(SURVEY)
    return replace(initial_state(mission), schedule=plan(mission, CONFIG))


def _cells(text, ch: str) -> list[tuple[int, int, str]]:
    """(row, column, style) of every cell showing `ch`, top to bottom."""
    styles = [""] * len(text.plain)
    for span in text.spans:
        styles[span.start : span.end] = [str(span.style)] * (span.end - span.start)
    out = []
    row = col = 0
    for c, style in zip(text.plain, styles, strict=True):
        if c == "\n":
            row, col = row + 1, 0
            continue
        if c == ch:
            out.append((row, col, style))
        col += 1
    return out


def test_the_layers_hold_the_areas_the_lanes_of_the_plan_and_the_photos(planned):
    mission = planned.mission
    layers = survey_layers(planned)
    assert layers.outlines == (mission.areas["field"].polygon, mission.areas["road"].polygon)
    assert layers.holes == mission.areas["field"].holes
    by_vehicle = {v.vehicle: v for v in layers.vehicles}
    runs = {r.vehicle: r for s in planned.schedule.surveys for r in s.runs}
    assert set(by_vehicle) == set(runs) == {"a", "b", "c"}
    for name, v in by_vehicle.items():
        assert v.lanes == runs[name].lanes and v.photos == ()
    assert [v.colour for v in layers.vehicles] == list(PALETTE[:3])  # file order, one colour each
    # photos heard join their vehicle; one from a vehicle without lanes is drawn too
    layers = survey_layers(replace(planned, photos={"a": ((120.0, 20.0),), "zz": ((1.0, 2.0),)}))
    assert {v.vehicle: v.photos for v in layers.vehicles if v.photos} == {"a": ((120.0, 20.0),), "zz": ((1.0, 2.0),)}
    # before a plan: the areas, no lanes
    before = survey_layers(initial_state(mission))
    assert before and before.outlines == layers.outlines and before.vehicles == ()
    # a mission without areas has nothing to draw
    assert not survey_layers(fixed_state())


def test_lanes_are_drawn_by_their_direction_on_a_canvas_whose_rows_are_two_columns_tall():
    assert lane_char((0, 0), (0, 100)) == "│"
    assert lane_char((0, 0), (100, 10)) == "─"
    assert lane_char((0, 0), (50, 100)) == "╱"  # north-east: 50 columns, 50 rows
    assert lane_char((0, 100), (50, 0)) == "╲"


def test_the_map_draws_the_areas_holes_lanes_in_each_vehicles_colour_and_photos(planned):
    state = replace(planned, photos={"a": ((480.0, 20.0), (480.0, 150.0)), "c": ((250.0, -25.0),)})
    text = draw_map(state, 80, 22)
    plain = text.plain
    assert plain.count(AREA) > 60 and plain.count(HOLE) > 12
    assert f"{AREA} area {HOLE} hole {LANES[0]} lanes {PHOTO} photo" in plain.splitlines()[-1]
    assert "map_field#1" not in plain and "sweep_road#1" not in plain  # the pieces' points are not named
    assert "gate" in plain and "base" in plain
    lanes = _cells(text, "│")
    colours = {style for _, _, style in lanes}
    assert {PALETTE[0], PALETTE[1]} <= colours  # a's and b's lanes, each in its colour
    # a's lanes lie east of b's (the field cut in two bands west-east by the plan)
    a_cols = {c for _, c, st in lanes if st == PALETTE[0]}
    b_cols = {c for _, c, st in lanes if st == PALETTE[1]}
    assert a_cols and b_cols and (min(a_cols) > max(b_cols) or max(a_cols) < min(b_cols))
    photos = _cells(text, PHOTO)
    assert len(photos) == 3 + 1  # three photos and the legend's
    assert sorted(st for _, _, st in photos[:-1]) == sorted([f"bold {PALETTE[0]}"] * 2 + [f"bold {PALETTE[2]}"])
    # the two photos of a: same column, the northern one higher
    (r1, c1, _), (r2, c2, _) = sorted(p for p in photos if p[2] == f"bold {PALETTE[0]}")
    assert c1 == c2 and r1 < r2


def test_a_mission_without_areas_draws_no_survey(planned):
    plain = draw_map(fixed_state(), 60, 16).plain
    assert AREA not in plain and HOLE not in plain and PHOTO not in plain and "lanes" not in plain
    assert SURVEY_ROW not in draw_timeline(fixed_state(), 90).plain
    assert piece_points(fixed_state().mission) == frozenset()
    assert piece_points(planned.mission) == {"map_field#1", "map_field#2", "sweep_road#1"}


def test_the_timeline_shows_each_survey_over_its_pieces(planned):
    spans = {s.task: s for s in survey_spans(planned)}
    assert set(spans) == {"map_field", "sweep_road"}
    field = spans["map_field"]
    placed = {t.task: t for t in planned.schedule.tasks}
    assert field.pieces == ("map_field#1", "map_field#2")
    assert field.start == min(placed[p].start for p in field.pieces)
    assert field.end == max(placed[p].end for p in field.pieces)
    assert set(field.vehicles) == {"a", "b"} and not field.done and not field.late
    lines = draw_timeline(planned, 100).plain.splitlines()
    survey_rows = [i for i, line in enumerate(lines) if line.startswith(SURVEY_ROW)]
    assert survey_rows and all(not line.startswith(SURVEY_ROW) for line in lines[1 : survey_rows[0]])
    below = "\n".join(lines[survey_rows[0] :])
    assert "[map_field (2 pieces: " in below and "[sweep_road (1 piece: c)" in below
    assert any(line.startswith("a ") and "map_field#" in line for line in lines)
    # a late piece makes its survey late; every piece done, done
    late = replace(planned, late_tasks=frozenset({"map_field#2"}), done_tasks=frozenset({"sweep_road#1"}))
    spans = {s.task: s for s in survey_spans(late)}
    assert spans["map_field"].late and not spans["map_field"].done and spans["sweep_road"].done
    assert "!map_field (2 pieces" in draw_timeline(late, 100).plain


def test_a_photo_is_where_camera_feedback_says_or_where_the_vehicle_was_at_camera_trigger(planned):
    origin = planned.mission.origin
    lat, lon = to_latlon(origin.lat, origin.lon, 120.0, 80.0)
    fb = mavlink.MAVLink_camera_feedback_message(0, 1, 0, 3, round(lat * 1e7), round(lon * 1e7), 40, 40, 0, 0, 0, 0, 0)
    e, n = photo_spot(fb, origin, None)
    assert abs(e - 120.0) < 0.05 and abs(n - 80.0) < 0.05
    nowhere = mavlink.MAVLink_camera_feedback_message(0, 1, 0, 3, 0, 0, 0, 0, 0, 0, 0, 0, 0)
    assert photo_spot(nowhere, origin, None) is None
    trigger = mavlink.MAVLink_camera_trigger_message(1_000_000, 4)
    assert photo_spot(trigger, origin, None) is None  # no position heard yet
    lat, lon = to_latlon(origin.lat, origin.lon, -30.0, 210.0)
    at = Position(lat=lat, lon=lon, alt=40.0, relative_alt=40.0, heading=None, time=1.0)
    vehicle = VehicleState(
        sysid=1, compid=1, kind="copter", mav_type=2, autopilot=12, custom_mode=0, mode="MISSION", armed=True,
        system_status=4, last_heartbeat=1.0, first_seen=0.0, position=at,
    )  # fmt: skip
    e, n = photo_spot(trigger, origin, vehicle)
    assert abs(e + 30.0) < 0.05 and abs(n - 210.0) < 0.05
    assert photo_spot(mavlink.MAVLink_heartbeat_message(2, 3, 0, 0, 4, 3), origin, vehicle) is None


def test_photos_are_kept_per_vehicle_oldest_first_up_to_a_bound(planned):
    state = planned.with_photos({"a": [(1.0, 1.0)], "b": []})
    assert state.photos == {"a": ((1.0, 1.0),)}
    assert planned.with_photos({"a": []}) is planned
    many = state.with_photos({"a": [(float(i), 0.0) for i in range(PHOTOS_KEPT + 5)]})
    assert len(many.photos["a"]) == PHOTOS_KEPT and many.photos["a"][-1] == (PHOTOS_KEPT + 4.0, 0.0)


@pytest.mark.parametrize("tab", ["timeline", "map"])
async def test_the_offline_console_plans_the_survey_example_and_shows_it(tab):
    """`gcs console missions/examples/survey.yaml --offline`, then p."""
    mission = load_mission(SURVEY)
    backend = PlanOnlyBackend(mission, CONFIG)
    app = ConsoleApp(backend)
    app.animation_level = "none"
    async with app.run_test(size=(100, 30)) as pilot:
        await pilot.press("p")
        await app_until(app, pilot, lambda: app.state.schedule is not None, "the survey planned")
        await pilot.press("1" if tab == "timeline" else "2")
        await pilot.pause()
        app.clear_notifications()
        await pilot.pause()
        text = screen_text(app)
    if tab == "map":
        assert text.count(AREA) > 60 and text.count(HOLE) > 12 and "│" in text
    else:
        assert "survey" in text and "map_field (2 pieces" in text
    check_snapshot(f"screen_100x30_survey_{tab}", _steady(text))


def _steady(text: str) -> str:
    """The screen less what changes from run to run (the solve's wall time)."""
    import re

    return re.sub(r"\(\d+\.\d\d s\)|in \d+\.\d\d s", "(… s)", text)


@pytest.mark.slow
@pytest.mark.timeout(120)
async def test_the_live_console_draws_the_photos_the_stub_reports_by_camera_feedback(tmp_path):
    """The survey example on stub vehicles over real UDP: p, s; the copters' CAMERA_FEEDBACK become dots."""
    from shapely.geometry import Point, Polygon

    from gcs.console.live import LiveBackend
    from sitl_stub.fleet import StubFleet
    from tests.console.console_helpers import confirmed
    from tests.integration.conftest import mission_on_free_port

    scale = 10
    path, _ = mission_on_free_port(tmp_path, "survey.yaml")
    mission = load_mission(path)
    field = Polygon(mission.areas["field"].polygon, mission.areas["field"].holes)
    fleet = StubFleet.from_mission_file(path, speedup=scale, ready_after=0.5)
    with fleet.run_in_thread():
        backend = LiveBackend(path, mission, time_scale=scale, planner_config=CONFIG)
        app = ConsoleApp(backend)
        try:
            async with app.run_test(size=(100, 30)) as pilot:
                await app_until(app, pilot, lambda: all(r.health == "ok" for r in app.state.vehicles), "the fleet")
                await pilot.press("p")
                await app_until(app, pilot, lambda: app.state.schedule is not None, "the survey planned")
                await confirmed(app, pilot, "s")

                def taken(sysid: int, name: str) -> int:
                    n = fleet.vehicles[sysid].payloads.triggered
                    return n if n >= 3 and len(app.state.photos.get(name, ())) == n else 0

                await app_until(app, pilot, lambda: taken(1, "a") and taken(2, "b"), "a's and b's photos", timeout=60)
                for name in "ab":  # each where the copter was over the field (the stub's turns lie outside it)
                    spots = app.state.photos[name]
                    assert sum(field.buffer(5).contains(Point(p)) for p in spots) >= len(spots) - 1, spots
                await pilot.press("2")
                await pilot.pause()
                assert screen_text(app).count(PHOTO) >= 2  # the legend's and at least one dot
                await pilot.press("q")  # armed vehicles: the console asks first
                await pilot.pause()
                await pilot.press("s")  # make them safe and quit
                await app_until(app, pilot, lambda: backend.closed, "closed", timeout=30)
        finally:
            backend.shutdown()
