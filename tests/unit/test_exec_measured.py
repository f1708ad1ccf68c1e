"""A repair plans with the battery each vehicle reports, not the mission file's (issue 23, item 3): a copter
not heard of yet when its partner's battery fails is waited for, so that it is not given more than it has."""

from __future__ import annotations

import asyncio
from types import SimpleNamespace

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.execution import repair_loop
from gcs.execution.controller import Controller
from gcs.execution.fleetlinks import FleetLinks
from gcs.execution.listening import Listener
from gcs.execution.monitor import remaining_consumption
from gcs.execution.repair_loop import RepairLoop
from gcs.execution.signals import BatteryLevel, Record, RequestRepair
from gcs.fleetplan import prepare
from missions.loader.read import load_mission
from missions.planner import PlannerConfig, plan
from missions.repair import RepairPolicy
from vehicles.link import Received
from vehicles.link.registry import Registry

CONFIG = PlannerConfig(workers=1, seed=0)

# two copters of 100 units; t1, t2 must be done, t3, t4 are worth doing; each photo consumes 20
PAIR = """\
mission: battery-pair
origin: {lat: -35.363262, lon: 149.165237, alt: 584}
weights: {time: 1.0, reward: 10.0, cost: 0.1}
map:
  points: {base: [0, 0], p1: [60, 0], p2: [0, 60], p3: [120, 0], p4: [0, 120]}
vehicles:
  a: {kind: copter, sysid: 1, start: base, speed: 10, services: {fly: 1, cam_ir: 1}, consumables: {battery: 100}}
  b: {kind: copter, sysid: 2, start: base, speed: 10, services: {fly: 1, cam_ir: 1}, consumables: {battery: 100}}
goals:
  g: {all: [t1, t2]}
tasks:
  t1: {at: p1, recipes: [{name: r, needs: {cam_ir: 1}, duration: [20, 20], reward: 5, cost: 1, consumes: {battery: 20}}]}
  t2: {at: p2, recipes: [{name: r, needs: {cam_ir: 1}, duration: [20, 20], reward: 5, cost: 1, consumes: {battery: 20}}]}
  t3: {at: p3, optional: true, recipes: [{name: r, needs: {cam_ir: 1}, duration: [20, 20], reward: 5, cost: 1,
       consumes: {battery: 20}}]}
  t4: {at: p4, optional: true, recipes: [{name: r, needs: {cam_ir: 1}, duration: [20, 20], reward: 5, cost: 1,
       consumes: {battery: 20}}]}
"""


@pytest.fixture(scope="module")
def fleet(tmp_path_factory):
    path = tmp_path_factory.mktemp("measured") / "pair.yaml"
    path.write_text(PAIR)
    mission = load_mission(path)
    fleet = prepare(mission, plan(mission, CONFIG))
    mine = {v: sorted(t.task for t in fleet.schedule.tasks if v in t.agents) for v in "ab"}
    assert len(mine["a"]) == 2 and len(mine["b"]) == 2, mine  # each copter has half of the work
    return fleet


def low_battery_of_a(ctrl: Controller) -> RequestRepair:
    out = ctrl.observe(BatteryLevel(vehicle="a", remaining=30.0), 1.0)  # 30 left, its plan needs 40
    (req,) = [a for a in out if isinstance(a, RequestRepair)]
    assert req.failure.kind == "battery_low" and req.failure.vehicle == "a"
    return req


def test_a_vehicle_whose_battery_is_not_reported_yet_is_unmeasured(fleet):
    ctrl = Controller(fleet)
    assert ctrl.unmeasured() == ["a", "b"]
    ctrl.observe(BatteryLevel(vehicle="b", remaining=70.0), 0.5)
    assert ctrl.unmeasured() == ["a"]
    ctrl.progress.lost.add("a")  # a lost vehicle is not waited for
    assert ctrl.unmeasured() == []


def test_a_repair_waits_for_the_partner_s_battery_and_gives_it_no_more_than_it_has(fleet):
    ctrl = Controller(fleet)
    req = low_battery_of_a(ctrl)
    assert "b" in ctrl.unmeasured()
    actions: list = []
    loop = RepairLoop(
        CONFIG,
        RepairPolicy(),
        controller=lambda: ctrl,
        dispatch=actions.extend,
        record=actions.append,
        now=lambda: 2.0,
        approve=None,
    )

    async def run() -> None:
        repair = asyncio.create_task(loop.repair(req))
        await asyncio.sleep(0.3)  # b's first SYS_STATUS arrives while the repair waits: 70 % of 100 units
        ctrl.observe(BatteryLevel(vehicle="b", remaining=70.0), 1.5)
        await asyncio.wait_for(repair, 60)

    asyncio.run(run())
    assert ctrl.plan.version == 2, [a for a in actions if isinstance(a, Record)]
    need = remaining_consumption(ctrl.plan, ctrl.progress, "b").get("battery", 0.0)
    assert 0 < need <= 70.0, f"b is given {need} units with 70 left"
    # b's next report raises no second low-battery event (it did before: all four tasks, 80 units, given to b)
    out = ctrl.observe(BatteryLevel(vehicle="b", remaining=70.0), 3.0)
    assert not [a for a in out if isinstance(a, Record) and a.kind == "event"], out
    assert not [a for a in actions if isinstance(a, Record) and a.kind == "warning"]


def test_battery_status_is_a_battery_level_as_sys_status_is(fleet):
    """PX4 streams BATTERY_STATUS beside SYS_STATUS: the controller sees either (battery 0, -1 is unknown)."""
    mav = mavlink.MAVLink(None, srcSystem=2, srcComponent=1)
    registry = Registry()
    beat = mav.heartbeat_encode(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, 0, 0, 0)
    beat.pack(mav)
    registry.receive(beat, 0.0)
    listener = Listener(FleetLinks(fleet.mission), lambda obs: None)

    def seen(remaining: int, battery: int = 0) -> list:
        msg = mav.battery_status_encode(battery, 0, 0, 2500, [3800] * 10, -1, -1, -1, remaining)
        msg.pack(mav)
        return listener.observations(
            "b", SimpleNamespace(registry=registry), Received(sysid=2, compid=1, msg=msg, time=1.0)
        )

    assert seen(64) == [BatteryLevel(vehicle="b", remaining=64.0)]
    assert seen(-1) == [] and seen(50, battery=1) == []


def test_a_battery_that_never_comes_delays_the_repair_a_bounded_time_and_says_so(fleet, monkeypatch):
    monkeypatch.setattr(repair_loop, "MEASURE_WAIT_S", 0.3)
    ctrl = Controller(fleet)
    req = low_battery_of_a(ctrl)
    actions: list = []
    loop = RepairLoop(
        CONFIG,
        RepairPolicy(),
        controller=lambda: ctrl,
        dispatch=actions.extend,
        record=actions.append,
        now=lambda: 2.0,
        approve=None,
    )
    asyncio.run(asyncio.wait_for(loop.repair(req), 60))  # b never reports: the repair is not held for ever
    (warning,) = [a for a in actions if isinstance(a, Record) and a.kind == "warning"]
    assert warning.vehicles == ["b"] and "no battery reported" in warning.detail
    assert ctrl.plan.version == 2, "planned anyway, with what is known"


def test_a_repair_that_raises_is_reported_as_repair_failed(fleet, monkeypatch):
    """A bug in the solve (an IndexError) becomes a `repair_failed` record and the from-scratch retry, not a
    task that dies silently with the run left repairing."""
    ctrl = Controller(fleet)
    req = low_battery_of_a(ctrl)
    ctrl.observe(BatteryLevel(vehicle="b", remaining=70.0), 1.5)

    def broken(*args, **kwargs):
        raise IndexError("list index out of range")

    monkeypatch.setattr(repair_loop.repairing, "repair", broken)
    actions: list = []
    loop = RepairLoop(
        CONFIG,
        RepairPolicy(),
        controller=lambda: ctrl,
        dispatch=actions.extend,
        record=actions.append,
        now=lambda: 2.0,
        approve=None,
    )
    asyncio.run(asyncio.wait_for(loop.repair(req), 60))
    failed = [a for a in actions if isinstance(a, Record) and a.kind == "repair_failed"]
    assert len(failed) == 1 and "IndexError" in failed[0].error, actions
    assert [a for a in actions if isinstance(a, RequestRepair) and a.event == req.event], actions  # from scratch next
