"""Holes are not flown over: a lane split by a hole resumes past it, the vehicle flying round the hole's
boundary buffered by a margin, the shorter way; in the layout, the plan's paths and the vehicles' steps."""

from __future__ import annotations

import itertools

import pytest
import yaml
from shapely.geometry import LineString, Point, Polygon

from gcs.fleetplan import prepare
from missions import load_mission
from missions.benchmarks.survey_cases import generate
from missions.model import Area, Footprint, Survey
from missions.planner import PlannerConfig, plan
from missions.survey import covered_fraction
from missions.survey.lanes import HOLE_MARGIN
from missions.survey.pieces import Flyer, _layout
from tests.conftest import EXAMPLES
from vehicles.from_plan import steps_for
from vehicles.steps import Goto, Sweep

PINNED = PlannerConfig(workers=1, seed=0, time_limit=20, explain=False)
SQUARE = ((0.0, 0.0), (400.0, 0.0), (400.0, 400.0), (0.0, 400.0))
HOLE = ((150.0, 120.0), (250.0, 120.0), (250.0, 300.0), (150.0, 300.0))


def _crossings(path, holes) -> list[tuple]:
    """The segments of a path that pass through a hole's interior (more than touching it)."""
    out = []
    for a, b in itertools.pairwise(path):
        seg = LineString([a, b])
        out += [(a, b) for h in holes if seg.intersection(h).length > 1e-6]
    return out


def test_a_lane_split_by_a_hole_goes_round_it_the_shorter_way_at_the_margin():
    area = Area(name="f", polygon=SQUARE, holes=(HOLE,))
    flyer = Flyer(name="a", footprint=Footprint(across=50, along=40), speed=10, kind="copter")
    lay = _layout("t", Survey(area="f", service="cam", pieces=1), area, (flyer,))
    p = lay.pattern("a", [1])
    hole = Polygon(HOLE)
    assert _crossings(p.path, [hole]) == []
    near = [q for q in map(Point, p.path) if hole.exterior.distance(q) < HOLE_MARGIN + 1]
    assert near  # the way round follows the boundary buffered by the margin, never closer
    assert all(hole.exterior.distance(q) >= HOLE_MARGIN - 1e-6 and not hole.contains(q) for q in near)
    # the shorter way: round the nearer side of the 100 m wide hole, never more than half of it off the lane
    rounded = 0
    for one, two in itertools.pairwise(p.lanes):
        if abs(one.end[0] - two.start[0]) < 1e-6 and 150 < one.end[0] < 250:
            i, j = p.path.index(one.end), p.path.index(two.start)
            assert j > i + 1
            rounded += 1
            assert all(abs(q[0] - one.end[0]) <= 50 + HOLE_MARGIN + 1e-6 for q in p.path[i:j])
    assert rounded >= 2
    for lane in p.lanes:
        assert LineString([lane.start, lane.end]).intersection(hole).length < 1e-6  # no lane reaches over it
    covered = covered_fraction(area, [(ph, flyer.footprint) for ph in p.photos()])
    assert covered >= 0.995  # the margin next to the hole is still photographed


@pytest.mark.parametrize("seed", [3, 4, 10])
def test_no_planned_path_of_a_generated_area_crosses_a_hole(seed):
    case = generate(seed)
    holes = [Polygon(h) for h in case.mission.areas["field"].holes]
    assert holes  # these seeds have holes
    s = plan(case.mission, PINNED)
    (survey,) = s.surveys
    assert survey.covered >= 0.995
    for run in survey.runs:
        assert run.path and _crossings(run.path, holes) == []
        lanes = {pt for lane in run.lanes for pt in lane}
        assert lanes <= set(run.path)  # the path flies every lane's ends


def _flown(mission, steps, vehicle) -> list[tuple[float, float]]:
    """Every point a vehicle's steps fly through, from its start."""
    out = [mission.map.points[mission.vehicles[vehicle].start]]
    for step in steps:
        if isinstance(step, Goto):
            out += [(w.east, w.north) for w in step.way]
        elif isinstance(step, Sweep):
            out += [(w.east, w.north) for w, _ in step.way]
    return out


@pytest.mark.parametrize("seed", [0, 4, 9, 10])
def test_no_leg_of_a_vehicle_crosses_a_hole_from_its_start_to_its_end(seed):
    case = generate(seed)
    mission = case.mission
    holes = [Polygon(h) for h in mission.areas["field"].holes]
    s = plan(mission, PINNED)
    fleet = prepare(mission, s)
    for vehicle in mission.vehicles:
        steps = steps_for(fleet.net, mission, s, vehicle)
        assert _crossings(_flown(mission, steps, vehicle), holes) == []


def test_a_leg_that_would_cross_the_pond_goes_round_it(tmp_path):
    doc = yaml.safe_load((EXAMPLES / "survey.yaml").read_text())
    del doc["vehicles"]["c"], doc["areas"]["road"], doc["tasks"]["sweep_road"], doc["tasks"]["meet"]
    doc["map"]["points"] |= {"pad": [200, 200], "north": [200, 380]}  # south and north of the pond
    for v in ("a", "b"):
        doc["vehicles"][v]["start"] = "pad"
    doc["tasks"]["look"] = {"at": "north", "recipes": [{"name": "l", "needs": {"fly": 1}, "duration": [5, 5]}]}
    doc["tasks"]["map_field"]["after"] = ["look"]
    doc["goals"] = {"mapped": {"all": ["look", "map_field"]}}
    path = tmp_path / "m.yaml"
    path.write_text(yaml.safe_dump(doc), encoding="utf-8")
    mission = load_mission(path)
    s = plan(mission, PINNED)
    fleet = prepare(mission, s)
    pond = [Polygon(h) for h in mission.areas["field"].holes]
    (looker,) = s.task("look").agents
    steps = steps_for(fleet.net, mission, s, looker)
    flown = _flown(mission, steps, looker)
    assert _crossings([flown[0], (200.0, 380.0)], pond)  # straight, the leg would cross it
    assert _crossings(flown, pond) == []
    assert flown.index((200.0, 380.0)) > 1  # it flew round: points between the pad and the task


def test_the_example_vehicles_fly_round_the_pond_in_their_steps():
    mission = load_mission(EXAMPLES / "survey.yaml")
    schedule = plan(mission, PINNED)
    fleet = prepare(mission, schedule)
    pond = [Polygon(h) for h in mission.areas["field"].holes]
    for vehicle in ("a", "b"):
        steps = steps_for(fleet.net, mission, schedule, vehicle)
        assert any(isinstance(step, Sweep) for step in steps)
        assert _crossings(_flown(mission, steps, vehicle), pond) == []
    back = [r for s in schedule.to_dict()["surveys"] for r in s["runs"]]
    assert all(r["path"] for r in back)
