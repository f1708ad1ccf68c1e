"""A vehicle killed (issue 23, finding 5): its autopilot's heartbeat and its camera component's stop together.
What is diagnosed is the vehicle (one `vehicle_lost`), not its camera first, and nothing is sent to it after
(pure: the controller fed heartbeats on one clock, mission time = wall time)."""

from __future__ import annotations

import pytest

from gcs.execution.controller import ControlConfig, Controller
from gcs.execution.monitor import Monitor, MonitorConfig, Progress
from gcs.execution.signals import ComponentStatus, Heartbeat, PauseVehicle, Record, SetCurrent, SetMode, Upload
from gcs.fleetplan import prepare
from missions.planner import PlannerConfig, plan

DT = 0.05  # the runner's tick


@pytest.fixture(scope="module")
def paper_plan(paper_mission):
    return prepare(paper_mission, plan(paper_mission, PlannerConfig(workers=1, seed=0)))


def beats(ctrl: Controller, until: float, dead: dict[str, float]) -> list[tuple[float, object]]:
    """Every vehicle beats at 1 Hz (at x.5 s), b's IR camera at 1 Hz (at x.0 s, half a second before its
    autopilot); a vehicle in `dead` sends nothing from that time on. The controller ticks every DT."""
    log: list[tuple[float, object]] = []
    for k in range(round(until / DT) + 1):
        now = k * DT
        frac = round(now % 1.0, 6)
        obs = []
        for v in ctrl.plan.items:
            if now >= dead.get(v, float("inf")):
                continue
            if frac == 0.5:
                obs.append(Heartbeat(vehicle=v, wall=now, mode="AUTO", armed=True))
            if frac == 0.0 and v == "b":
                obs.append(ComponentStatus(vehicle=v, service="cam_ir", ok=True, wall=now))
        for o in obs:
            log += [(now, a) for a in ctrl.observe(o, now, wall=now)]
        log += [(now, a) for a in ctrl.tick(now, now)]
    return log


def events(log, vehicle: str) -> list[tuple[float, str]]:
    return [(t, a.data["kind"]) for t, a in log if isinstance(a, Record) and a.kind == "event" and a.vehicle == vehicle]


def test_a_killed_vehicle_is_one_vehicle_lost_not_its_camera_first_and_nothing_is_sent_to_it(paper_plan):
    ctrl = Controller(paper_plan, config=ControlConfig(monitor=MonitorConfig(heartbeat_timeout=5.0)))
    log = beats(ctrl, 20.0, dead={"b": 10.0})  # b's last heartbeat at 9.5 s, its camera's at 9.0 s
    got = events(log, "b")
    # today's code said service_lost (camera silent 5 s at 14.05 s, the autopilot "only" 4.55 s) first
    assert [k for _, k in got] == ["vehicle_lost"], got
    assert got[0][0] == pytest.approx(14.55, abs=DT)
    assert ctrl.unreachable("b") and not ctrl.unreachable("a")
    lost_at = got[0][0]
    sent = [a for t, a in log if t >= lost_at and isinstance(a, SetCurrent | SetMode | Upload | PauseVehicle)]
    assert not [a for a in sent if a.vehicle == "b"], sent


def test_a_camera_silent_while_its_vehicle_beats_is_still_a_lost_service(paper_plan):
    ctrl = Controller(paper_plan, config=ControlConfig(monitor=MonitorConfig(heartbeat_timeout=5.0)))
    log = []
    for k in range(round(20.0 / DT) + 1):
        now = k * DT
        if round(now % 1.0, 6) == 0.5:
            log += ctrl.observe(Heartbeat(vehicle="b", wall=now, mode="AUTO", armed=True), now, wall=now)
        if round(now % 1.0, 6) == 0.0 and now < 10.0:
            log += ctrl.observe(ComponentStatus(vehicle="b", service="cam_ir", ok=True, wall=now), now, wall=now)
        log += [(now, a) for a in ctrl.tick(now, now)]
    got = [a.data for _, a in log if isinstance(a, Record) and a.kind == "event"]
    assert [(d["kind"], d["vehicle"], d["service"]) for d in got] == [("service_lost", "b", "cam_ir")]
    assert not ctrl.unreachable("b")


def test_an_autopilot_and_its_camera_timed_out_in_the_same_tick_are_one_vehicle_lost(paper_plan):
    # a loaded machine: the loop stalled, the next tick finds both past their time-out
    mon, active, prog = Monitor(MonitorConfig(heartbeat_timeout=5.0)), Controller(paper_plan).plan, Progress()
    mon.observe(ComponentStatus(vehicle="b", service="cam_ir", ok=True, wall=9.0), active, prog)
    mon.observe(Heartbeat(vehicle="b", wall=9.5), active, prog)
    got = mon.tick(0.0, 30.0, active, prog)
    assert [(d.kind, d.vehicle) for d in got if d.vehicle == "b"] == [("vehicle_lost", "b")]
