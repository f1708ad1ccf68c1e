"""Geofence and rally points: the loader's checks, the geometry, the travel model keeping copters and rovers
inside their fence (round a zone, or not at all, said so), and the items they become."""

from __future__ import annotations

import json
from dataclasses import replace

import pytest

from missions.errors import MissionFileError, PlanningError
from missions.fence import LocalZone, inside, leg_problem, local_zones, segments_meet, to_local
from missions.loader import load_mission, parse_mission
from missions.model import Origin
from missions.planner import PlannerConfig, plan
from missions.travel import TravelModel
from tests.conftest import EXAMPLES
from vehicles.fence_items import fence_items, rally_items
from vehicles.files.errors import ItemsFileError
from vehicles.files.qgc_plan import PlanFile, dumps_plan, loads_plan, read_plan
from vehicles.geo import to_latlon

ORIGIN = Origin(lat=43.565, lon=1.474)
BASE = """
mission: f
origin: {lat: 43.5650, lon: 1.4740, alt: 0}
map:
  points: {base: [0, 0], ridge: [400, 0], north: [200, 150], lake: [200, 0]}
vehicles:
  a: {kind: copter, sysid: 1, start: base, speed: 10, services: {fly: 1}}
tasks:
  t: {at: ridge, recipes: [{name: r, needs: {fly: 1}, duration: 5}]}
"""


def ll(east: float, north: float) -> str:
    lat, lon = to_latlon(ORIGIN.lat, ORIGIN.lon, east, north)
    return f"[{lat:.7f}, {lon:.7f}]"


def problems(text: str) -> list[str]:
    with pytest.raises(MissionFileError) as e:
        parse_mission(text, source="f.yaml")
    return [f"{p.path}: {p.message}" for p in e.value.problems]


def test_the_loader_names_every_bad_zone_and_rally_point_at_once():
    text = (
        BASE
        + """geofence:
  - {polygon: [[43.56, 1.47], [43.57, 1.48]], inclusion: false}
  - {polygon: [[43.56, 1.47], [95, 1.48], base], inclusion: maybe}
  - {circle: {center: ridge, radius: -3}}
  - {polygon: [base, ridge, lake], inclusion: false}
  - {polygon: [base, ridge, north], circle: {center: base, radius: 5}, inclusion: true}
  - {circle: {center: [43.56, 200], radius: 5}, inclusion: true}
rally:
  - {at: ridgx}
  - [1, 2]
  - [43.56, 1.47, -5]
"""
    )
    got = problems(text)
    assert got == [
        "geofence[0].polygon: a polygon needs at least 3 vertices ([lat, lon] or point names), got 2",
        "geofence[1].inclusion: expected true (stay inside) or false (keep out), got 'maybe'",
        "geofence[1].polygon[1][0]: must be at most 90 degrees (latitude), got 95",
        "geofence[2]: missing required key 'inclusion' (true: stay inside, false: keep out)",
        "geofence[2].circle.radius: must be greater than 0 m, got -3",
        "geofence[3].polygon: the polygon's vertices lie on one line: it encloses nothing",
        "geofence[4]: a zone is exactly one of 'polygon' or 'circle'",
        "geofence[5].circle.center[1]: must be at most 180 degrees (longitude), got 200",
        "rally[0]: missing required key 'alt'",
        "rally[0].at: unknown point 'ridgx' (did you mean 'ridge'?); map.points has base, ridge, north, lake",
        "rally[1]: expected [lat, lon, alt] or {at: POINT, alt: M}, got a list [1, 2]",
        "rally[2][2]: must be at least 0 m above home, got -5",
    ]
    vehicle = BASE.replace("services: {fly: 1}}", "services: {fly: 1}, geofence: {circle: 3}, rally: 7}")
    assert problems(vehicle) == [
        "vehicles.a.geofence: expected a list of zones, each {polygon: [[lat, lon], ...], inclusion: true} or "
        "{circle: {center: [lat, lon], radius: M}, inclusion: false}, got a mapping",
        "vehicles.a.rally: expected a list of rally points, each [lat, lon, alt] or {at: POINT, alt: M}, got a number",
    ]


def test_a_vehicle_s_own_fence_and_rally_replace_the_mission_s():
    text = BASE.replace(
        "  a: {",
        "  b: {kind: copter, sysid: 2, start: base, speed: 10, services: {fly: 1}, "
        "geofence: [], rally: [{at: north, alt: 20}]}\n  a: {",
    )
    text += f"geofence:\n  - {{circle: {{center: {ll(200, 0)}, radius: 30}}, inclusion: false}}\n"
    text += "rally:\n  - [43.5652, 1.4742, 30]\n"
    m = parse_mission(text)
    assert len(m.fence_of("a")) == 1 and m.fence_of("b") == ()
    assert [(p.lat, p.lon, p.alt) for p in m.rally_of("a")] == [(43.5652, 1.4742, 30.0)]
    (own,) = m.rally_of("b")
    assert to_local(ORIGIN, own.lat, own.lon) == pytest.approx((200, 150), abs=1e-6) and own.alt == 20
    # the planner keeps a's leg out of the zone (round by north) but flies b straight
    s = plan(m, PlannerConfig(workers=1, seed=0))
    legs = {leg.agent: leg.path for leg in s.travel}
    assert legs.get("a", ("base", "north", "ridge")) == ("base", "north", "ridge")
    if "b" in legs:
        assert legs["b"] == ("base", "ridge")


def test_geometry_inside_meets_and_legs():
    square = LocalZone(inclusion=False, label="z", polygon=((0, 0), (10, 0), (10, 10), (0, 10)))
    assert inside(square, (5, 5)) and not inside(square, (15, 5)) and not inside(square, (-1, -1))
    assert segments_meet((0, 0), (2, 2), (0, 2), (2, 0)) and not segments_meet((0, 0), (1, 1), (2, 2), (3, 0))
    assert segments_meet((0, 0), (2, 0), (2, 0), (3, 5))  # touching counts
    assert leg_problem([square], (-5, 5), (15, 5)) == "crosses exclusion polygon z"
    assert leg_problem([square], (-5, 15), (15, 15)) is None
    assert leg_problem([square], (5, 5), (15, 5)) == "one end is inside exclusion polygon z"
    keep_in = LocalZone(inclusion=True, label="k", polygon=square.polygon)
    assert leg_problem([keep_in], (1, 1), (9, 9)) is None
    assert leg_problem([keep_in], (1, 1), (20, 9)) == "one end is outside inclusion polygon k"
    # a concave inclusion zone (a U): both ends inside, the straight leg leaves it
    u = LocalZone(
        inclusion=True, label="u", polygon=((0, 0), (30, 0), (30, 30), (20, 30), (20, 10), (10, 10), (10, 30), (0, 30))
    )
    assert leg_problem([u], (5, 25), (25, 25)) == "leaves inclusion polygon u"
    circle = LocalZone(inclusion=False, label="c", center=(0, 0), radius=10)
    assert leg_problem([circle], (-20, 9), (20, 9)) == "crosses exclusion circle c"
    assert leg_problem([circle], (-20, 11), (20, 11)) is None
    zones = local_zones(
        ORIGIN,
        parse_mission(BASE + f"geofence: [{{circle: {{center: {ll(30, -40)}, radius: 5}}, inclusion: true}}]").geofence,
    )
    assert zones[0].center == pytest.approx((30, -40), abs=0.02) and zones[0].label == "geofence[0]"


def test_a_copter_routes_round_an_exclusion_zone_or_the_planner_says_why_it_cannot():
    fenced = BASE + f"geofence:\n  - {{circle: {{center: {ll(200, 0)}, radius: 60}}, inclusion: false}}\n"
    m = parse_mission(fenced)
    travel = TravelModel(m)
    a = m.vehicles["a"]
    route = travel.route(a, "base", "ridge")
    assert route is not None and route.path == ("base", "north", "ridge")
    assert route.length == pytest.approx(2 * (200**2 + 150**2) ** 0.5)
    assert travel.seconds(a, "base", "ridge") == pytest.approx(route.length / 10)
    assert travel.route(a, "base", "north").path == ("base", "north")  # clear: straight
    s = plan(m, PlannerConfig(workers=1, seed=0))
    assert [leg.path for leg in s.travel] == [("base", "north", "ridge")]
    assert s.tasks[0].start >= route.length / 10
    # without the way round (no point north) the task cannot be reached, and the planner says why
    blocked = parse_mission(fenced.replace("north: [200, 150], ", ""))
    with pytest.raises(PlanningError) as e:
        plan(blocked, PlannerConfig(workers=1, seed=0))
    assert e.value.status == "infeasible"
    assert e.value.conflicts == (
        "task 't' is required and no recipe of it can be served: recipe 'r' needs fly 1 needed, "
        "0 can get there (geofence: a: the straight line base-ridge crosses exclusion circle "
        "geofence[0], and no way around it through the map's points)",
    )
    # a task point inside an exclusion zone, or outside the inclusion zone
    inside_zone = parse_mission(fenced.replace("at: ridge", "at: lake"))
    with pytest.raises(PlanningError) as e:
        plan(inside_zone, PlannerConfig(workers=1, seed=0))
    assert "(geofence: a: lake is inside exclusion circle geofence[0])" in e.value.conflicts[0]


def test_a_rover_s_road_through_a_zone_is_closed_for_it():
    text = BASE.replace("kind: copter", "kind: rover").replace("services: {fly: 1}", "services: {drive: 1}")
    text = text.replace("needs: {fly: 1}", "needs: {drive: 1}").replace(
        "  points:", "  roads: [[base, ridge], [base, north], [north, ridge]]\n  points:"
    )
    fenced = (
        text + f"geofence:\n  - {{polygon: [{ll(180, -20)}, {ll(220, -20)}, {ll(220, 20)}, {ll(180, 20)}], "
        f"inclusion: false}}\n"
    )
    m = parse_mission(fenced)
    assert TravelModel(m).route(m.vehicles["a"], "base", "ridge").path == ("base", "north", "ridge")
    assert TravelModel(parse_mission(text)).route(m.vehicles["a"], "base", "ridge").path == ("base", "ridge")


def test_fence_and_rally_items_are_what_qgroundcontrol_sends():
    m = load_mission(EXAMPLES / "fence.yaml")
    items = fence_items(m.fence_of("a"))
    assert [it.command_name for it in items] == ["MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION"] * 4 + [
        "MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION"
    ]
    assert [it.seq for it in items] == [0, 1, 2, 3, 4] and {it.mission_type for it in items} == {1}
    assert [it.param1 for it in items] == [4.0, 4.0, 4.0, 4.0, 40.0]
    assert (items[4].x, items[4].y) == (43.56617, 1.4766) and items[0].frame == 0
    rally = rally_items(m.rally_of("a"))
    assert [(it.command, it.mission_type, it.frame, it.z) for it in rally] == [(5100, 2, 3, 30.0), (5100, 2, 3, 40.0)]
    # the copters' straight line base-ridge crosses the village: they go round
    s = plan(m, PlannerConfig(workers=1, seed=0))
    travel = TravelModel(m)
    zones = travel.zones(m.vehicles["a"])
    pts = m.map.points
    for leg in s.travel:
        for p, q in zip(leg.path, leg.path[1:], strict=False):
            assert leg_problem(zones, pts[p], pts[q]) is None, (leg.agent, p, q)


def test_a_plan_file_carries_the_fence_and_rally_points_as_qgroundcontrol_writes_them(tmp_path):
    from gcs.cli import main

    assert (
        main(
            [
                "export",
                str(EXAMPLES / "fence.yaml"),
                "--format",
                "qgc-plan",
                "--out",
                str(tmp_path),
                "--workers",
                "1",
                "--quiet",
            ]
        )
        == 0
    )
    doc = json.loads((tmp_path / "fenced-survey.b.plan").read_text())
    assert doc["geoFence"] == {
        "circles": [{"circle": {"center": [43.56617, 1.4766], "radius": 40.0}, "inclusion": False, "version": 1}],
        "polygons": [
            {
                "inclusion": True,
                "polygon": [[43.5641, 1.47276], [43.5641, 1.48268], [43.56967, 1.48268], [43.56967, 1.47276]],
                "version": 1,
            }
        ],
        "version": 2,
    }
    assert doc["rallyPoints"]["version"] == 2
    assert [p[2] for p in doc["rallyPoints"]["points"]] == [30.0, 40.0]
    assert doc["rallyPoints"]["points"][0] == [43.5652, 1.4743, 30.0]
    back = read_plan(tmp_path / "fenced-survey.b.plan")
    m = load_mission(EXAMPLES / "fence.yaml")
    assert back.geofence == m.fence_of("b") and back.rally == m.rally_of("b")
    # a plan without them has the empty sections QGroundControl writes
    assert json.loads(dumps_plan(PlanFile(items=(), home=None)))["geoFence"] == {
        "circles": [],
        "polygons": [],
        "version": 2,
    }
    with pytest.raises(ItemsFileError, match=r"geoFence.circles\[0\].circle.center: expected 2 numbers"):
        loads_plan(
            json.dumps(
                {
                    "fileType": "Plan",
                    "mission": {"items": []},
                    "geoFence": {"circles": [{"circle": {"center": [1], "radius": 3}}]},
                }
            )
        )


def test_a_saved_plan_that_flies_through_a_zone_no_longer_fits_the_file():
    from missions.plan_check import check_plan

    m = parse_mission(BASE)
    straight = plan(m, PlannerConfig(workers=1, seed=0))
    assert [leg.path for leg in straight.travel] == [("base", "ridge")] and check_plan(m, straight) == ()
    fenced = parse_mission(
        BASE + f"geofence:\n  - {{circle: {{center: {ll(200, 0)}, radius: 60}}, inclusion: false}}\n"
    )
    assert [(p.path, p.message) for p in check_plan(fenced, straight)] == [
        ("travel[0].path", "a: the leg base-ridge crosses exclusion circle geofence[0]")
    ]
    assert check_plan(fenced, plan(fenced, PlannerConfig(workers=1, seed=0))) == ()


def test_an_unplaced_task_no_vehicle_may_serve_is_explained_not_a_traceback_under_a_fence():
    """The report asked the fence why a vehicle cannot reach a task with no point (KeyError: None)."""
    fenced = BASE + f"geofence:\n  - {{circle: {{center: {ll(200, 0)}, radius: 60}}, inclusion: false}}\n"
    m = parse_mission(fenced.replace("{at: ridge, recipes:", "{recipes:"))
    t = m.tasks["t"]
    only_b = replace(t, recipes=tuple(replace(r, vehicle="b") for r in t.recipes))  # as a survey piece is
    with pytest.raises(PlanningError) as e:
        plan(replace(m, tasks={"t": only_b}), PlannerConfig(workers=1, seed=0))
    assert e.value.conflicts == (
        "task 't' is required and no recipe of it can be served: recipe 'r' needs fly 1 needed, 0 can get there",
    )
