"""One solve shares a survey's pieces among unequal vehicles with the point tasks; its plan covers the area,
says who flies what, and becomes lanes with the camera triggered by distance, for each firmware."""

from __future__ import annotations

import itertools
import json

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.fleetplan import prepare
from missions import load_mission
from missions.planner import PlannerConfig, plan
from missions.schedule import Schedule
from tests.conftest import EXAMPLES
from vehicles.firmware import ARDUPILOT, PX4_FIRMWARE

C = mavlink
PINNED = PlannerConfig(workers=1, seed=0, time_limit=30)


@pytest.fixture(scope="module")
def mission():
    return load_mission(EXAMPLES / "survey.yaml")


@pytest.fixture(scope="module")
def schedule(mission):
    return plan(mission, PINNED)


def test_every_piece_is_flown_once_by_one_vehicle_that_can_and_the_area_is_covered(mission, schedule):
    assert schedule.status == "optimal"
    flown = {}
    for st in schedule.tasks:
        piece = mission.tasks[st.task].piece
        if piece is not None:
            (vehicle,) = st.agents
            assert st.recipe.endswith(f".{vehicle}")
            flown[st.task] = vehicle
    assert set(flown) == {n for n, t in mission.tasks.items() if t.piece}
    assert {v for p, v in flown.items() if p.startswith("sweep_road")} == {"c"}
    assert {v for p, v in flown.items() if p.startswith("map_field")} <= {"a", "b"}
    by_task = {s.task: s for s in schedule.surveys}
    assert set(by_task) == {"map_field", "sweep_road"}
    for s in schedule.surveys:
        assert s.covered >= 0.995
        assert sorted(k for r in s.runs for k in r.pieces) == sorted(
            t.piece[1] for t in mission.tasks.values() if t.piece and t.piece[0] == s.task
        )
    # the meeting waits for both surveys: it starts after the last piece of each
    meet = schedule.task("meet")
    assert all(meet.start >= st.end for st in schedule.tasks if st.task != "meet")


def test_both_copters_share_the_field_by_their_speed(mission, schedule):
    runs = next(s for s in schedule.surveys if s.task == "map_field").runs
    pieces = {v: sum(len(r.pieces) for r in runs if r.vehicle == v) for v in ("a", "b")}
    assert pieces["a"] > 0 and pieces["b"] > 0
    assert pieces["a"] >= pieces["b"]  # a is faster with the same spacing: it takes at least as many


def test_adjacent_pieces_of_one_vehicle_are_one_run(mission, schedule):
    for s in schedule.surveys:
        mine: dict[str, list] = {}
        for r in sorted(s.runs, key=lambda r: r.start):
            steps = {b - a for a, b in itertools.pairwise(r.pieces)}
            assert steps <= {1} or steps <= {-1}
            mine.setdefault(r.vehicle, []).append(r)
        for runs in mine.values():
            for r1, r2 in itertools.pairwise(runs):
                step = r2.pieces[0] - r1.pieces[-1]
                way = r1.pieces[-1] - r1.pieces[-2] if len(r1.pieces) > 1 else step
                assert abs(step) != 1 or step != way, f"{r1.pieces} then {r2.pieces} should be one run"


def test_the_plan_json_round_trips_and_is_the_same_with_a_pinned_seed(mission, schedule):
    d = schedule.to_dict()
    assert d["surveys"][0]["runs"][0]["lanes"]
    again = plan(mission, PINNED).to_dict()
    d.pop("solve_seconds"), again.pop("solve_seconds")
    assert json.dumps(d, sort_keys=True) == json.dumps(again, sort_keys=True)
    back = Schedule.from_dict(json.loads(schedule.to_json()))
    assert [len(r.lanes) for s in back.surveys for r in s.runs] == [
        len(r.lanes) for s in schedule.surveys for r in s.runs
    ]


def test_other_examples_have_no_surveys_key(paper_mission):
    assert "surveys" not in plan(paper_mission, PINNED).to_dict()


def test_each_lane_is_waypoints_with_the_camera_on_at_its_start_and_off_at_its_end(mission, schedule):
    fleet = prepare(mission, schedule)
    for vehicle in ("a", "b", "c"):
        items = fleet.items[vehicle]
        trig = [it for it in items if it.command == C.MAV_CMD_DO_SET_CAM_TRIGG_DIST]
        lanes = sum(len(r.lanes) for s in schedule.surveys for r in s.runs if r.vehicle == vehicle)
        assert len(trig) == 2 * lanes > 0
        on_off = [it.param1 > 0 for it in trig]
        assert on_off == [True, False] * lanes  # on, off, on, off: never two lanes at once
        for it in trig:
            before = items[it.seq - 1]
            assert before.command == C.MAV_CMD_NAV_WAYPOINT  # set once the lane's end point is reached
            assert it.param3 == (1.0 if it.param1 > 0 else 0.0)  # a photo at once where a lane starts
        for fw in (ARDUPILOT, PX4_FIRMWARE):
            assert [fw.refusal(fw.on_wire(it)) for it in items] == [None] * len(items)


def test_ardupilot_reads_the_trigger_distance_back_as_sent(mission, schedule):
    fleet = prepare(mission, schedule)
    it = next(i for i in fleet.items["a"] if i.command == C.MAV_CMD_DO_SET_CAM_TRIGG_DIST and i.param1)
    stored = ARDUPILOT.stored(ARDUPILOT.on_wire(it))
    assert (stored.param1, stored.param3) == (pytest.approx(it.param1, rel=1e-6), 1.0)


def test_gcs_export_writes_the_lanes_for_mission_planner(tmp_path):
    from gcs.cli import main

    path = str(EXAMPLES / "survey.yaml")
    assert main(["export", path, "--format", "wpl", "--out", str(tmp_path), "--workers", "1"]) == 0
    for vehicle in ("a", "b", "c"):
        rows = (tmp_path / f"field-survey.{vehicle}.waypoints").read_text().splitlines()[1:]
        commands = [int(r.split("\t")[3]) for r in rows]
        on = commands.count(C.MAV_CMD_DO_SET_CAM_TRIGG_DIST)
        assert on >= 2 and on % 2 == 0, vehicle
