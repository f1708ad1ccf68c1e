"""Time-outs in one clock: link time-outs are wall seconds, windows mission seconds, and no transition
fires for a vehicle that is lost or silent (pure: the controller fed observations, mission and wall times).

The fleet here runs at 20 mission seconds per wall second (`--time-scale 20`), as in issue 11: a 5 s
heartbeat time-out is 100 mission seconds, long enough for the plan to reach a synchronisation with
the silent vehicle.
"""

from __future__ import annotations

import pytest

from gcs.execution.controller import ControlConfig, Controller
from gcs.execution.evidence import shoots
from gcs.execution.monitor import MonitorConfig
from gcs.execution.signals import (
    CurrentSet,
    Heartbeat,
    ItemReached,
    MissionCurrent,
    ModeCommanded,
    PhotoTaken,
    Record,
    RequestRepair,
    SetCurrent,
    SetMode,
)
from gcs.fleetplan import prepare
from missions.planner import PlannerConfig, plan

HOLD = 17  # MAV_CMD_NAV_LOITER_UNLIM
SCALE = 20.0  # mission seconds per wall second


@pytest.fixture(scope="module")
def paper_plan(paper_mission):
    return prepare(paper_mission, plan(paper_mission, PlannerConfig(workers=1, seed=0)))


def controller(fleet, **monitor) -> Controller:
    return Controller(fleet, config=ControlConfig(monitor=MonitorConfig(**monitor)))


def wall(now: float) -> float:
    return now / SCALE


def stereo_start(ctrl: Controller) -> str:
    net = ctrl.plan.net
    return next(t for t in net.transitions if "stereo" in ctrl.plan.tasks_in(net.post(t)))


class Fleet:
    """Vehicles that beat, obey SetCurrent and drive to their next hold at once, on a 20× clock; a
    vehicle in `mute` (from a mission time on) sends nothing and hears nothing."""

    def __init__(self, ctrl: Controller) -> None:
        self.ctrl = ctrl
        self.at = {v: 0 for v in ctrl.plan.items}
        self.mute: dict[str, tuple[float, float]] = {}  # vehicle -> [from, until) mission time
        self.frozen: dict[str, float] = {}  # vehicle -> mission time from which it beats but stays where it is
        self.log: list[tuple[float, object]] = []  # (mission time, action)

    def muted(self, v: str, now: float) -> bool:
        lo, hi = self.mute.get(v, (float("inf"), float("inf")))
        return lo <= now < hi

    def apply(self, actions, now: float) -> None:
        for a in actions:
            self.log.append((now, a))
            v = getattr(a, "vehicle", None)
            if v is None or self.muted(v, now):
                continue
            if isinstance(a, SetMode):
                self.apply(self.ctrl.observe(ModeCommanded(vehicle=v, mode=a.mode), now, wall(now)), now)
            if isinstance(a, SetCurrent):
                self.at[v] = a.seq
                self.apply(self.ctrl.observe(CurrentSet(vehicle=v, seq=a.seq), now, wall(now)), now)

    def step(self, now: float) -> None:
        for v in self.at:
            if self.muted(v, now):
                continue
            self.apply(self.ctrl.observe(Heartbeat(vehicle=v, wall=wall(now)), now, wall(now)), now)
            if now >= self.frozen.get(v, float("inf")):
                continue
            seq = self.at[v]  # the heartbeat may have fired a transition that released it
            items = self.ctrl.plan.items[v]
            nxt = next((i for i in range(max(seq, 1), len(items)) if items[i].command == HOLD), None)
            if nxt is None:
                self.apply(self.ctrl.observe(ItemReached(vehicle=v, seq=len(items) - 1), now, wall(now)), now)
                continue
            self.at[v] = nxt
            if any(shoots(it) for it in items[seq:nxt]):  # its camera reports the picture, as the stub's does
                photo = PhotoTaken(vehicle=v, message="CAMERA_IMAGE_CAPTURED")
                self.apply(self.ctrl.observe(photo, now, wall(now)), now)
            self.apply(self.ctrl.observe(MissionCurrent(vehicle=v, seq=nxt), now, wall(now)), now)

    def run(self, until: float, start: float = 0.0, dt: float = 5.0) -> None:
        now = start
        while now <= until:
            self.step(now)
            self.apply(self.ctrl.tick(now, wall(now)), now)
            now += dt

    def sent(self, vehicle: str, after: float, cls=SetCurrent) -> list:
        return [a for t, a in self.log if t >= after and isinstance(a, cls) and a.vehicle == vehicle]

    def records(self, kind: str) -> list[Record]:
        return [a for _, a in self.log if isinstance(a, Record) and a.kind == kind]


def test_no_transition_fires_for_a_vehicle_silent_since_before_it_and_it_is_lost_after_the_wall_time_out(paper_plan):
    ctrl = controller(paper_plan, heartbeat_timeout=5.0)
    fleet = Fleet(ctrl)
    t = stereo_start(ctrl)
    fleet.mute["b"] = (100.0, float("inf"))  # b holds at the stereo start (since mission 5), then its link dies
    fleet.run(250.0)
    assert ctrl.progress.current["b"] == ctrl.plan.holds["b"][t], "b had arrived at the stereo start"
    assert ctrl.plan.net.transition(t).time < 195.0, "the plan reaches the stereo start within the time-out"
    assert not fleet.sent("b", after=100.0), "nothing sent to the silent vehicle"
    assert not [r for r in fleet.records("firing") if "b" in r.data["vehicles"] and r.time >= 100.0]
    assert t not in ctrl.progress.fired and "stereo" not in ctrl.progress.running
    lost = [r for r in fleet.records("event") if r.data["kind"] == "vehicle_lost"]
    assert [r.data["vehicle"] for r in lost] == ["b"]
    # b was last heard at mission 95 (wall 4.75): lost 5 wall seconds later, 100 mission seconds at 20×
    assert lost[0].time == pytest.approx(200.0)
    assert "wall clock" in lost[0].data["detail"]
    assert [a for _, a in fleet.log if isinstance(a, RequestRepair)] and ctrl.phase == "repairing"


def test_a_silent_vehicle_heard_again_before_the_time_out_fires_at_once(paper_plan):
    ctrl = controller(paper_plan, heartbeat_timeout=5.0)
    fleet = Fleet(ctrl)
    t = stereo_start(ctrl)
    planned = ctrl.plan.net.transition(t).time
    fleet.mute["b"] = (planned - 60.0, planned + 15.0)  # 3.75 wall seconds of silence around the start
    fleet.run(planned + 10.0)
    assert t not in ctrl.progress.fired, "b silent for more than silent_after: its partners wait"
    assert not fleet.records("event"), "within the heartbeat time-out"
    out = ctrl.observe(Heartbeat(vehicle="b", wall=wall(planned + 15.0)), planned + 15.0, wall(planned + 15.0))
    released = {a.vehicle for a in out if isinstance(a, SetCurrent)}
    assert released == set(ctrl.plan.net.transition(t).agents) and t in ctrl.progress.fired


def test_a_heartbeat_older_than_the_time_out_stops_a_firing_before_the_monitor_has_ticked(paper_plan):
    ctrl = controller(paper_plan, heartbeat_timeout=5.0)
    fleet = Fleet(ctrl)
    t = stereo_start(ctrl)
    fleet.mute["b"] = (100.0, float("inf"))
    fleet.frozen["a"] = 66.0  # a is late: it reaches the stereo start only after b's time-out
    fleet.run(195.0)  # the last tick: b silent 5.0 wall seconds, not more
    assert not fleet.records("event")
    a_hold = ctrl.plan.holds["a"][t]
    assert ctrl.progress.current["a"] == a_hold - 1 and "scout" in ctrl.progress.done, "a is on its way"
    out = ctrl.observe(MissionCurrent(vehicle="a", seq=a_hold), 200.0, wall(200.0))  # b silent 5.25 s
    assert not [a for a in out if isinstance(a, SetCurrent)] and t not in ctrl.progress.fired
    out = ctrl.tick(200.0, wall(200.0))
    assert [r.data["vehicle"] for r in out if isinstance(r, Record) and r.kind == "event"] == ["b"]
    assert not [a for a in out if isinstance(a, SetCurrent)], "a waits for the repair, not released alone"


def test_a_lost_vehicle_s_partner_is_not_released_alone_while_the_repair_runs(paper_plan):
    ctrl = controller(paper_plan, heartbeat_timeout=1.0)
    fleet = Fleet(ctrl)
    t = stereo_start(ctrl)
    fleet.mute["b"] = (100.0, float("inf"))
    fleet.run(ctrl.plan.net.transition(t).time + 20.0)
    assert ctrl.phase == "repairing" and "b" in ctrl.progress.lost
    assert ctrl.progress.current["a"] == ctrl.plan.holds["a"][t], "a waits at the stereo start"
    assert t not in ctrl.progress.fired and not fleet.sent("a", after=100.0)


def test_the_heartbeat_time_out_counts_wall_seconds_and_windows_mission_seconds(paper_plan):
    ctrl = controller(paper_plan, heartbeat_timeout=5.0)
    for v in "abcd":
        ctrl.observe(Heartbeat(vehicle=v, wall=0.0), 0.0, 0.0)
    # a thousand mission seconds in one wall second (a fast time scale): no vehicle is lost
    assert not [r for r in ctrl.tick(1000.0, 1.0) if isinstance(r, Record) and r.data.get("kind") == "vehicle_lost"]
    ctrl2 = controller(paper_plan, heartbeat_timeout=5.0)
    for v in "abcd":
        ctrl2.observe(Heartbeat(vehicle=v, wall=0.0), 0.0, 0.0)
    # but the scout window (start by 300 mission s) is missed at 303 mission seconds, whatever the wall says
    late = [r for r in ctrl2.tick(303.0, 1.0) if isinstance(r, Record) and r.kind == "event"]
    assert [(r.data["kind"], r.data["task"]) for r in late][:1] == [("late", "scout")]


def test_the_runner_on_injected_clocks_and_its_frozen_snapshot(paper_plan):
    from gcs.execution.runner import RunConfig, Runner

    t = {"clock": 1000.0, "wall": 5.0}
    runner = Runner(
        paper_plan.mission,
        paper_plan,
        RunConfig(time_scale=SCALE),
        emit=lambda r: None,
        clock=lambda: t["clock"],
        wall=lambda: t["wall"],
    )
    assert runner.snapshot() is None  # no controller before the run
    t["clock"] += 2.0
    assert runner.now() == pytest.approx(2.0 * SCALE)  # mission seconds from the injected clock
    runner.controller = ctrl = controller(paper_plan)
    snap = runner.snapshot()
    assert snap.phase == "executing" and snap.now is None and snap.proposal is None  # not live yet
    ctrl.progress.current["a"] = 7
    ctrl.stops.paused.add("a")
    assert "a" not in snap.current and not snap.paused, "a snapshot does not follow the controller"
    assert runner.snapshot().current["a"] == 7 and runner.snapshot().paused == {"a"}
