"""Per-vehicle MAVLink items from the plan net: holds at every synchronisation point, kinds respected."""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.fleetplan import prepare
from missions.planner import PlannerConfig, plan
from vehicles.builder import Frame, ItemError, build_items, check_items
from vehicles.geo import to_latlon, to_local
from vehicles.items import MissionItem
from vehicles.kinds import COPTER, ROVER
from vehicles.steps import Goto, Hold, Waypoint, Work

C = mavlink


@pytest.fixture(scope="module")
def fleet(paper_mission):
    return prepare(paper_mission, plan(paper_mission, PlannerConfig(workers=1, seed=0)))


def test_local_frame_round_trip_and_scale():
    lat, lon = to_latlon(43.565, 1.474, 1000.0, 2000.0)
    assert lat == pytest.approx(43.565 + 2000 / 111_319.49, abs=1e-6)
    east, north = to_local(43.565, 1.474, lat, lon)
    assert (east, north) == (pytest.approx(1000.0, abs=1e-6), pytest.approx(2000.0, abs=1e-6))


def test_every_vehicle_holds_at_every_transition_it_takes_part_in(fleet):
    net = fleet.net
    for name, items in fleet.items.items():
        holds = [it.ref for it in items if it.command == C.MAV_CMD_NAV_LOITER_UNLIM]
        mine = [t for t in net.transitions if name in net.transition(t).agents]
        assert sorted(holds) == sorted(mine), name
        assert len(set(holds)) == len(holds)


def test_items_start_with_home_and_copters_take_off_and_land(fleet, paper_mission):
    for name, items in fleet.items.items():
        assert [it.seq for it in items] == list(range(len(items)))
        assert items[0].ref == "home"
        kind = paper_mission.vehicles[name].kind
        if kind == "copter":
            assert items[1].command == C.MAV_CMD_NAV_TAKEOFF
            assert items[-1].command == C.MAV_CMD_NAV_LAND
        else:
            assert all(it.command not in (C.MAV_CMD_NAV_TAKEOFF, C.MAV_CMD_NAV_LAND) for it in items)


def test_each_task_is_its_service_actions_and_a_wait_of_its_duration(fleet, paper_mission):
    s = fleet.schedule
    for t in s.tasks:
        for v in t.agents:
            items = fleet.items[v]
            waits = [it for it in items if it.command == C.MAV_CMD_NAV_LOITER_TIME and it.ref == f"p:{t.task}"]
            if waits:
                assert waits[0].param1 == pytest.approx(t.end - t.start)
    # the stereo pair shoots: each camera vehicle triggers its camera
    stereo = s.task("stereo")
    for v in stereo.agents:
        cmds = {it.command for it in fleet.items[v]}
        assert C.MAV_CMD_DO_DIGICAM_CONTROL in cmds, v


def test_rovers_follow_the_planned_road_path(fleet, paper_mission):
    for leg in fleet.schedule.travel:
        if paper_mission.vehicles[leg.agent].kind != "rover":
            continue
        wps = [
            (round(it.x, 7), round(it.y, 7)) for it in fleet.items[leg.agent] if it.command == C.MAV_CMD_NAV_WAYPOINT
        ]
        for point in leg.path[1:]:
            e, n = paper_mission.map.points[point]
            lat, lon = to_latlon(paper_mission.origin.lat, paper_mission.origin.lon, e, n)
            assert (round(lat, 7), round(lon, 7)) in wps, (leg.agent, point)


def test_every_item_links_back_to_the_plan(fleet):
    refs = set(fleet.net.places) | set(fleet.net.transitions) | {"home", "takeoff", "land", "end"}
    for items in fleet.items.values():
        assert all(it.ref in refs for it in items)


def test_a_rover_refuses_takeoff():
    with pytest.raises(ItemError, match="rover does not execute: item 1: MAV_CMD_NAV_TAKEOFF"):
        check_items(
            ROVER,
            [MissionItem(seq=0, command=C.MAV_CMD_NAV_WAYPOINT), MissionItem(seq=1, command=C.MAV_CMD_NAV_TAKEOFF)],
        )


def test_builder_by_kind_on_hand_made_steps():
    home = Waypoint(name="base", east=0.0, north=0.0)
    frame = Frame(origin_lat=43.0, origin_lon=1.0, home=home, altitude=25.0)
    steps = [
        Hold(ref="t:1"),
        Goto(ref="p:go", way=(Waypoint(name="x", east=100.0, north=0.0),)),
        Hold(ref="t:2"),
        Work(ref="p:mark", services={"marker": 1}, duration=12.5),
    ]
    copter = build_items(COPTER, steps, frame)
    assert [it.command for it in copter] == [
        C.MAV_CMD_NAV_WAYPOINT,
        C.MAV_CMD_NAV_TAKEOFF,
        C.MAV_CMD_NAV_LOITER_UNLIM,
        C.MAV_CMD_NAV_WAYPOINT,
        C.MAV_CMD_NAV_LOITER_UNLIM,
        C.MAV_CMD_DO_SET_RELAY,
        C.MAV_CMD_NAV_LOITER_TIME,
        C.MAV_CMD_DO_SET_RELAY,
        C.MAV_CMD_NAV_LAND,
    ]
    assert copter[3].z == 25.0 and copter[-1].z == 0.0
    assert (copter[5].param2, copter[7].param2) == (1.0, 0.0)  # relay on, then off
    rover = build_items(ROVER, steps, frame)
    assert rover[1].command == C.MAV_CMD_NAV_LOITER_UNLIM and rover[-1].ref == "end"


def test_mission_file_extends_the_service_table(paper_mission):
    from dataclasses import replace

    from missions.model import ServiceCommand

    m = replace(
        paper_mission,
        commands={
            "radio": ServiceCommand(
                service="radio", command="DO_SET_SERVO", params=(9.0, 1900.0), end_params=(9.0, 1100.0)
            )
        },
    )
    fp = prepare(m, plan(m, PlannerConfig(workers=1, seed=0)))
    relay_vehicle = next(iter(fp.schedule.task("relay").agents))
    servo = [it for it in fp.items[relay_vehicle] if it.command == C.MAV_CMD_DO_SET_SERVO]
    assert [(it.param1, it.param2) for it in servo] == [(9.0, 1900.0), (9.0, 1100.0)]


def test_a_vehicle_serving_a_longer_task_beside_its_own_stays_until_it_ends(paper_mission):
    from missions.net.build import build_net
    from missions.schedule import Schedule, ScheduledTask, TravelLeg
    from vehicles.from_plan import items_for

    tasks = (
        ScheduledTask(
            task="relay", recipe="radio-relay", start=100.0, end=130.0, agents={"b": {"radio": 1}}, at="ridge"
        ),
        ScheduledTask(
            task="stereo",
            recipe="stereo-eo",
            start=100.0,
            end=140.0,
            agents={"a": {"cam_eo": 1}, "b": {"cam_eo": 1}},
            at="ridge",
        ),
    )
    travel = tuple(
        TravelLeg(agent=v, origin="base", to="ridge", start=0.0, end=50.0, path=("base", "ridge")) for v in ("a", "b")
    )
    s = Schedule(
        mission="m", status="feasible", objective=0.0, makespan=140.0, solve_seconds=0.0, tasks=tasks, travel=travel
    )
    net = build_net(s)
    items = items_for(net, paper_mission, s, "b")
    waits = [it.param1 for it in items if it.command == C.MAV_CMD_NAV_LOITER_TIME]
    assert waits == [40.0]
    assert any(it.command == C.MAV_CMD_DO_DIGICAM_CONTROL for it in items)
