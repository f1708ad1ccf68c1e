"""Synchronisation timing (issue 23, finding 6): a transition fires as soon as the last of its vehicles is seen
arriving. A vehicle whose task ends with a DO item (a servo or relay set back) reaches its hold without a
MISSION_ITEM_REACHED of its own: MISSION_ITEM_REACHED of the task's LOITER_TIME is its arrival, not the
MISSION_CURRENT that follows up to a second later (pure: the controller fed the reports ArduPilot sends)."""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.execution.controller import Controller, next_nav
from gcs.execution.signals import ItemReached, MissionCurrent, Record, SetCurrent
from tests.sitl.ardupilot_missions import fleet_plan

NOW = 1000.0  # past every planned time: only the arrivals decide


def test_the_end_of_a_task_followed_by_a_do_item_is_the_arrival_at_its_hold_and_fires_at_once():
    ctrl = Controller(fleet_plan())
    items = ctrl.plan.items["c"]
    loiter = next(it.seq for it in items if it.command == mavlink.MAV_CMD_NAV_LOITER_TIME)
    do, hold = items[loiter + 1], items[loiter + 2]
    assert do.command == mavlink.MAV_CMD_DO_SET_RELAY and hold.command == mavlink.MAV_CMD_NAV_LOITER_UNLIM
    assert next_nav(items, loiter) == hold.seq
    for v in ("a", "c"):
        ctrl.observe(MissionCurrent(vehicle=v, seq=min(ctrl.plan.holds[v].values())), NOW)
    ctrl.tick(NOW, NOW)  # both leave their start
    ctrl.observe(ItemReached(vehicle="c", seq=loiter - 3), NOW)  # the transit waypoint: at the mark's start
    assert "mark" in ctrl.progress.running
    out = ctrl.observe(ItemReached(vehicle="c", seq=loiter), NOW)  # the mark's LOITER_TIME is over
    fired = [a for a in out if isinstance(a, Record) and a.kind == "firing"]
    assert [f.data["finished"] for f in fired] == [["mark"]], out
    assert [(a.vehicle, a.seq) for a in out if isinstance(a, SetCurrent)] == [("c", hold.seq + 1)]
