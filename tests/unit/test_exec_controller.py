"""The execution controller as pure logic: fed observations and the time, checked on the actions it returns."""

from __future__ import annotations

from dataclasses import replace

import pytest

from gcs.execution.controller import ControlConfig, Controller
from gcs.execution.evidence import shoots
from gcs.execution.monitor import MonitorConfig
from gcs.execution.repairing import RepairResult
from gcs.execution.resume import restore, saved_state
from gcs.execution.signals import (
    BatteryLevel,
    ComponentStatus,
    CurrentSet,
    Finished,
    Heartbeat,
    ItemReached,
    MissionCurrent,
    ModeCommanded,
    PauseVehicle,
    PhotoTaken,
    Record,
    RequestRepair,
    SetCurrent,
    SetMode,
    StatusText,
    Upload,
)
from gcs.fleetplan import prepare
from missions.model import Mission
from missions.planner import PlannerConfig, plan

HOLD = 17  # MAV_CMD_NAV_LOITER_UNLIM


@pytest.fixture(scope="module")
def paper_plan(paper_mission):
    return prepare(paper_mission, plan(paper_mission, PlannerConfig(workers=1, seed=0)))


def kinds(actions, cls):
    return [a for a in actions if isinstance(a, cls)]


def records(actions, kind):
    return [a for a in actions if isinstance(a, Record) and a.kind == kind]


class Walker:
    """Vehicles that obey SetCurrent at once and drive to their next hold instantly (the plan's logic only)."""

    def __init__(self, ctrl: Controller, beats: bool = False, blind: frozenset[str] = frozenset()) -> None:
        self.ctrl, self.beats = ctrl, beats
        self.blind = blind  # vehicles whose camera takes no picture (ArduPilot with CAM1_TYPE 0)
        self.at = {v: 0 for v in ctrl.plan.items}
        self.log: list = []

    def apply(self, actions) -> None:
        self.log += actions
        for a in actions:
            if isinstance(a, SetMode):  # as the runner does, just before it switches the vehicle
                self.log += self.ctrl.observe(ModeCommanded(vehicle=a.vehicle, mode=a.mode), 0.0)
            if isinstance(a, SetCurrent):
                self.at[a.vehicle] = a.seq
                self.log += self.ctrl.observe(CurrentSet(vehicle=a.vehicle, seq=a.seq), 0.0)

    def step(self, now: float, skip=()) -> list:
        """Each vehicle goes on to its next hold (or its last item) and says so."""
        out = []
        for v, seq in self.at.items():
            if v in skip:
                continue
            if self.beats:
                out += self.ctrl.observe(Heartbeat(vehicle=v, wall=now), now)
            items = self.ctrl.plan.items[v]
            nxt = next((i for i in range(max(seq, 1), len(items)) if items[i].command == HOLD), None)
            if nxt is None:
                out += self.ctrl.observe(ItemReached(vehicle=v, seq=len(items) - 1), now)
                continue
            self.at[v] = nxt
            if v not in self.blind and any(shoots(it) for it in items[seq:nxt]):  # reported, as the stub's
                out += self.ctrl.observe(PhotoTaken(vehicle=v, message="CAMERA_IMAGE_CAPTURED"), now)
            out += self.ctrl.observe(MissionCurrent(vehicle=v, seq=nxt), now)
        self.apply(out)
        return out

    def run(self, until: float, dt: float = 5.0, start: float = 0.0, skip=()) -> float:
        now = start
        while now <= until:
            self.step(now, skip)
            self.apply(self.ctrl.tick(now, wall=now))
            if self.ctrl.phase != "executing":
                break
            now += dt
        return now


def test_start_uploads_every_vehicle_unless_its_items_are_on_board(paper_plan):
    ctrl = Controller(paper_plan)
    ups = kinds(ctrl.start(0.0), Upload)
    assert sorted(u.vehicle for u in ups) == ["a", "b", "c", "d"]
    ctrl2 = Controller(paper_plan)
    out = ctrl2.start(0.0, onboard={"a": ctrl2.plan.digests["a"], "b": "stale"})
    assert sorted(u.vehicle for u in kinds(out, Upload)) == ["b", "c", "d"]
    assert records(out, "upload_skipped")[0].data["vehicle"] == "a"


def test_a_transition_fires_when_every_vehicle_has_arrived_and_its_time_has_come(paper_plan):
    ctrl = Controller(paper_plan)
    net, holds = ctrl.plan.net, ctrl.plan.holds
    t7 = next(
        t
        for t in net.transitions
        if net.transition(t).agents == {"c", "d"} and any(net.place(p).task == "reach_ridge" for p in net.post(t))
    )
    for v in "cd":
        first = min(holds[v].values())
        ctrl.observe(MissionCurrent(vehicle=v, seq=first), 0.0)
    ctrl.tick(0.0, 0.0)  # c and d leave base
    out = ctrl.observe(MissionCurrent(vehicle="c", seq=holds["c"][t7]), 150.0)
    assert not kinds(out, SetCurrent), "d has not arrived"
    out = ctrl.observe(MissionCurrent(vehicle="d", seq=holds["d"][t7]), 100.0)
    assert not kinds(out, SetCurrent), "too early"
    out = ctrl.tick(net.transition(t7).time, 0.0)
    rel = {a.vehicle: a.seq for a in kinds(out, SetCurrent)}
    assert rel == {"c": holds["c"][t7] + 1, "d": holds["d"][t7] + 1}
    assert records(out, "firing")[0].data["started"] == ["reach_ridge"]
    assert "reach_ridge" in ctrl.progress.running


def test_the_nominal_mission_runs_to_its_end(paper_plan):
    ctrl = Controller(paper_plan)
    w = Walker(ctrl)
    w.run(400.0)
    assert ctrl.phase == "done"
    assert kinds(w.log, Finished)[0].status == "complete"
    fired = [r.data["transition"] for r in records(w.log, "firing")]
    assert sorted(fired) == sorted(ctrl.plan.net.transitions)
    assert ctrl.progress.done == {t.task for t in paper_plan.schedule.tasks}


def test_heartbeat_timeout_is_a_lost_vehicle_whose_partners_react(paper_plan):
    ctrl = Controller(paper_plan, config=ControlConfig(monitor=MonitorConfig(heartbeat_timeout=3.0)))
    w = Walker(ctrl, beats=True)
    w.run(155.0)  # a and b are in stereo
    assert "stereo" in ctrl.progress.running
    for v in "acd":
        ctrl.observe(Heartbeat(vehicle=v, wall=158.0), 158.0)
    assert not kinds(ctrl.tick(158.0, wall=2.0), RequestRepair)
    out = ctrl.tick(160.0, wall=160.0)
    ev = records(out, "event")[0].data
    assert (ev["kind"], ev["vehicle"], ev["class"]) == ("vehicle_lost", "b", "unidentified")
    diag = records(out, "diagnosis")[0].data
    assert {"stereo", "rendezvous"} <= set(diag["direct"])  # every unfinished task of b
    assert {m.vehicle: m.mode for m in kinds(out, SetMode)} == {"a": "BRAKE"}  # b cannot hear; a was with it
    req = kinds(out, RequestRepair)[0]
    assert req.failure.kind == "vehicle_lost" and req.failure.vehicle == "b"
    assert "scout" in req.state.done and ctrl.phase == "repairing"


def test_payload_failure_of_an_identified_service_without_contingency_is_repaired(paper_plan):
    ctrl = Controller(paper_plan)
    w = Walker(ctrl)
    w.run(155.0)
    out = ctrl.observe(ComponentStatus(vehicle="b", service="cam_ir", ok=False, wall=1.0), 160.0)
    ev = records(out, "event")[0].data
    assert (ev["kind"], ev["class"], ev["event"]) == ("service_lost", "identified", "camera-loss")
    req = kinds(out, RequestRepair)[0]
    assert (req.failure.kind, req.failure.vehicle, req.failure.service, req.failure.task) == (
        "service_lost",
        "b",
        "cam_ir",
        "stereo",
    )
    assert sorted(m.vehicle for m in kinds(out, SetMode)) == ["a", "b"]


def paper_repair(*, schedule, mission) -> RepairResult:
    """A repair of the paper's cam_ir loss at node r:10, as missions.repair would report it (a fake solve)."""
    return RepairResult(
        schedule=schedule,
        mission=mission,
        level=3,
        node="r:10",
        scope_tasks=("stereo",),
        scope_vehicles=("a", "b"),
        changed_tasks=("stereo",),
        changed_vehicles=("a", "b"),
        dropped=(),
        seconds=0.01,
        attempts=(("r:10", "optimal", 0.01),),
    )


def eo_instead(schedule, now):
    """Stereo (and the relay alongside) from `now` with the EO recipe, the rendezvous later (a fake repair)."""
    dt = now + 40 - schedule.task("stereo").end
    tasks = []
    for t in schedule.tasks:
        if t.task == "stereo":
            t = replace(t, recipe="stereo-eo", start=now, end=now + 40, agents={v: {"cam_eo": 1} for v in t.agents})
        elif t.task == "relay":
            t = replace(t, start=now, end=now + 40)
        elif t.task == "rendezvous":
            t = replace(t, start=t.start + dt, end=t.end + dt)
        tasks.append(t)
    legs = tuple(
        replace(leg, start=leg.start + dt, end=leg.end + dt) if leg.origin == "ridge" and leg.agent in "ab" else leg
        for leg in schedule.travel
    )
    return replace(schedule, tasks=tuple(tasks), travel=legs, makespan=schedule.makespan + dt)


def b_camera_lost(paper_plan, config: ControlConfig | None = None) -> tuple[Controller, Walker]:
    """The paper plan walked to 155 s (a and b in stereo), then b's IR camera lost at 160 s."""
    ctrl = Controller(paper_plan, config=config)
    w = Walker(ctrl)
    w.run(155.0)
    w.apply(ctrl.observe(ComponentStatus(vehicle="b", service="cam_ir", ok=False, wall=1.0), 160.0))
    return ctrl, w


def eo_repair_at_162(ctrl: Controller, paper_plan) -> list:
    """The repair that gives b's stereo to an EO recipe from 165 s, arriving at 162 s: what the controller does."""
    return ctrl.repairs.repaired(
        1, paper_repair(schedule=eo_instead(paper_plan.schedule, 165.0), mission=paper_plan.mission), 162.0
    )


def test_a_repair_is_adopted_and_only_the_changed_vehicles_are_uploaded(paper_plan):
    ctrl, w = b_camera_lost(paper_plan)
    result = paper_repair(schedule=eo_instead(paper_plan.schedule, 165.0), mission=paper_plan.mission)
    out = ctrl.repairs.repaired(1, result, 162.0)
    w.apply(out)
    assert records(out, "repair")[0].data["level"] == 3
    ups = kinds(out, Upload)
    assert sorted(u.vehicle for u in ups) == ["a", "b"], "c and d are not touched"
    assert {m.vehicle: m.mode for m in kinds(out, SetMode)} == {"a": "AUTO", "b": "AUTO"}
    plan_rec = records(out, "plan")[0].data
    assert plan_rec["version"] == 2 and plan_rec["untouched"] == ["c", "d"]
    # a and b are dispatched to hold for the new stereo start, then the mission carries on to its end
    for a in kinds(out, SetCurrent):
        items = ctrl.plan.items[a.vehicle]
        assert items[a.seq].ref is not None
    w.run(500.0, start=165.0)
    assert ctrl.phase == "done"
    stereo = [r for r in records(w.log, "firing") if "stereo" in r.data["started"]]
    assert stereo[-1].data["version"] == 2


def test_partial_write_when_the_mission_keeps_its_length(paper_plan):
    ctrl, _ = b_camera_lost(paper_plan)
    # stereo shorter: only the LOITER_TIME of the stereo work changes
    s = paper_plan.schedule
    tasks = tuple(replace(t, end=t.end - 5) if t.task == "stereo" else t for t in s.tasks)
    out = ctrl.repairs.repaired(1, paper_repair(schedule=replace(s, tasks=tasks), mission=paper_plan.mission), 162.0)
    ups = {u.vehicle: u for u in kinds(out, Upload)}
    assert ups and all(u.partial for u in ups.values())
    assert all(len(u.items) < len(paper_plan.items[u.vehicle]) for u in ups.values())


def test_approval_mode_waits_for_the_operator(paper_plan):
    ctrl, _ = b_camera_lost(paper_plan, ControlConfig(approve=True))
    out = eo_repair_at_162(ctrl, paper_plan)
    assert records(out, "approval_needed") and not kinds(out, Upload)
    assert ctrl.phase == "approval"
    out = ctrl.repairs.approve(170.0)
    assert sorted(u.vehicle for u in kinds(out, Upload)) == ["a", "b"]


def test_a_failed_local_repair_asks_for_a_replan_from_scratch_then_holds_everyone(paper_plan):
    ctrl, _ = b_camera_lost(paper_plan)
    out = ctrl.repairs.repair_failed(1, "infeasible", 161.0)
    assert kinds(out, RequestRepair)
    out = ctrl.repairs.repair_failed(1, "still infeasible", 162.0)
    assert kinds(out, Finished)[-1].status == "failed"
    assert {m.mode for m in kinds(out, SetMode)} == {"RTL", "HOLD"}


@pytest.mark.parametrize("approve", [False, True])
def test_a_repair_that_comes_back_after_the_operator_took_everyone_out_is_ignored(paper_plan, approve):
    ctrl, _ = b_camera_lost(paper_plan, ControlConfig(approve=approve))
    assert ctrl.phase == "repairing"
    assert kinds(ctrl.operator.abort(None, 161.0), Finished)[0].status == "aborted"
    version = ctrl.plan.version
    out = eo_repair_at_162(ctrl, paper_plan)
    assert [r.kind for r in kinds(out, Record)] == ["repair_ignored"] and not kinds(out, Upload)
    assert ctrl.phase == "aborted" and ctrl.plan.version == version
    assert ctrl.repairs.repair_failed(1, "infeasible", 163.0) == []


def test_a_late_approval_solved_again_is_proposed_again(paper_plan):
    ctrl, _ = b_camera_lost(paper_plan, ControlConfig(approve=True))
    eo_repair_at_162(ctrl, paper_plan)
    assert ctrl.phase == "approval"
    again = ctrl.repairs.repaired(
        1, paper_repair(schedule=eo_instead(paper_plan.schedule, 200.0), mission=paper_plan.mission), 199.0
    )
    assert [r.kind for r in kinds(again, Record)] == ["repair", "approval_needed"] and ctrl.phase == "approval"
    assert kinds(ctrl.repairs.approve(201.0), Upload) and ctrl.phase == "executing"


def test_a_blocked_way_names_the_road(paper_plan):
    ctrl = Controller(paper_plan)
    w = Walker(ctrl)
    w.run(10.0)
    items = ctrl.plan.items["c"]
    ridge_seq = next(
        i
        for i, it in enumerate(items)
        if it.ref and it.ref.startswith("p:transit:c:1") and i + 1 < len(items) and items[i + 1].command == HOLD
    )
    out = ctrl.observe(StatusText(vehicle="c", text=f"Way blocked: stopped 15m short of #{ridge_seq}"), 60.0)
    ev = records(out, "event")[0].data
    assert ev["kind"] == "road_blocked" and ev["road"] == ["bridge", "ridge"]
    req = kinds(out, RequestRepair)[0]
    assert req.failure.road == ("bridge", "ridge") and req.failure.vehicle == "c"
    assert {m.vehicle: m.mode for m in kinds(out, SetMode)} == {"c": "HOLD"}


def _scout_due_by_60_without_a(paper_plan) -> tuple[Mission, Controller, Walker]:
    """The paper mission with scout to start by 60 s, and its plan walked to 40 s without a (which never gets to
    the hill)."""
    mission = paper_plan.mission
    tight = replace(
        mission,
        tasks={
            **mission.tasks,
            "scout": replace(mission.tasks["scout"], window=replace(mission.tasks["scout"].window, start=(0, 60))),
        },
    )
    ctrl = Controller(prepare(tight, paper_plan.schedule))
    w = Walker(ctrl)
    w.run(40.0, skip={"a"})  # a never gets to the hill
    return tight, ctrl, w


def test_a_vehicle_missing_the_latest_start_is_late(paper_plan):
    _, ctrl, w = _scout_due_by_60_without_a(paper_plan)
    w.apply(ctrl.tick(61.0, 61.0))
    assert not records(w.log, "event"), "within the grace"
    out = ctrl.tick(63.0, 63.0)
    ev = records(out, "event")[0].data
    assert (ev["kind"], ev["vehicle"], ev["task"]) == ("late", "a", "scout")


def test_a_lateness_queued_behind_a_repair_is_checked_again_on_the_new_plan_not_replayed(paper_plan):
    tight, ctrl, w = _scout_due_by_60_without_a(paper_plan)
    w.apply(ctrl.observe(ComponentStatus(vehicle="b", service="cam_ir", ok=False, wall=41.0), 41.0))
    assert ctrl.phase == "repairing"
    queued = records(ctrl.tick(63.0, 63.0), "event")
    assert [(e.data["kind"], e.data.get("queued")) for e in queued] == [("late", True)]
    out = ctrl.repairs.repaired(1, paper_repair(schedule=eo_instead(paper_plan.schedule, 165.0), mission=tight), 64.0)
    assert ctrl.plan.version == 2 and not records(out, "event"), "the queued lateness is not replayed"
    again = records(ctrl.tick(65.0, 65.0), "event")  # a is still not at the hill: late on the new plan too
    assert [(e.data["id"], e.data["kind"], e.data["task"]) for e in again] == [(2, "late", "scout")]


def test_battery_below_what_the_rest_of_the_plan_needs(paper_plan):
    ctrl = Controller(paper_plan)
    assert not records(ctrl.observe(BatteryLevel(vehicle="a", remaining=50.0), 1.0), "event")
    out = ctrl.observe(BatteryLevel(vehicle="a", remaining=5.0), 2.0)  # 45 of 900 left, the plan needs 95
    assert records(out, "event")[0].data["kind"] == "battery_low"


def test_pause_resume_and_abort_a_subteam(paper_plan):
    ctrl = Controller(paper_plan)
    sub = next(n for n, vs in ctrl.plan.team.subteams.items() if vs == {"c", "d"})
    out = ctrl.operator.pause(sub, 1.0)
    assert sorted(p.vehicle for p in kinds(out, PauseVehicle)) == ["c", "d"]
    ctrl.operator.resume("c", 2.0)
    assert ctrl.stops.paused == {"d"}
    out = ctrl.operator.abort(None, 3.0)
    assert {m.vehicle: m.mode for m in kinds(out, SetMode)} == {"a": "RTL", "b": "RTL", "c": "HOLD", "d": "HOLD"}
    assert kinds(out, Finished)[0].status == "aborted"
    with pytest.raises(KeyError):
        ctrl.plan.vehicles_of("nobody")


CHOICE = """
mission: choice
origin: {lat: 43.5, lon: 1.4, alt: 0}
map:
  points: {base: [0, 0], spot: [100, 0]}
vehicles:
  x: {kind: copter, sysid: 1, link: "udpin://127.0.0.1:14550", start: base, speed: 10, services: {cam: 1, fly: 1}}
  y: {kind: copter, sysid: 2, link: "udpin://127.0.0.1:14550", start: base, speed: 10, services: {cam: 1, fly: 1, zoom: 1}}
tasks:
  look:   {at: spot, recipes: [{name: snap, needs: {cam: 1}, duration: [10, 10]}]}
  relook: {at: spot, optional: true, recipes: [{name: snap2, needs: {cam: 1, zoom: 1}, duration: [10, 10]}]}
  go:     {after: [look], recipes: [{name: fly, needs: {fly: 1}, duration: [10, 10]}]}
events:
  - {name: blurred, kind: predicted, task: look, alternative: [relook]}
"""


def test_a_predicted_event_takes_the_branch_prepared_for_it():
    from gcs.execution.signals import Outcome
    from missions.branches import branch_plans
    from missions.loader import parse_mission

    mission = parse_mission(CHOICE)
    cfg = PlannerConfig(workers=1, seed=0)
    main = plan(mission, cfg)
    assert "relook" not in {t.task for t in main.tasks}
    branches, missing = branch_plans(mission, main, cfg)
    assert not missing and "relook" in {t.task for t in branches["blurred"][0].tasks}
    ctrl = Controller(prepare(mission, main), branches=branches)
    w = Walker(ctrl)
    look_end = main.task("look").end
    w.run(look_end, dt=1.0)
    assert "look" in ctrl.progress.done
    out = ctrl.observe(Outcome(event="blurred"), look_end + 1)
    w.apply(out)
    assert records(out, "event")[0].data["class"] == "predicted"
    assert not kinds(out, RequestRepair), "no solving"
    assert not [m for m in kinds(out, SetMode) if m.why.startswith("reaction")], "no reaction"
    # y gets a whole new mission while flying its old one: it holds while it is replaced, then goes on
    order = [(type(a).__name__, getattr(a, "mode", None)) for a in out if getattr(a, "vehicle", None) == "y"]
    assert order == [("SetMode", "BRAKE"), ("Upload", None), ("SetCurrent", None), ("SetMode", "AUTO")]
    new = records(out, "plan")[0].data
    assert new["version"] == 2 and "relook" in new["tasks"]
    w.run(200.0, dt=1.0, start=look_end + 2)
    assert ctrl.phase == "done" and "relook" in ctrl.progress.done


def test_an_identified_event_switches_to_its_contingency_when_it_still_fits():
    from missions.loader import load_mission
    from missions.net.hierarchy import team_plan
    from missions.repair import contingencies
    from tests.conftest import EXAMPLES

    mission = load_mission(EXAMPLES / "paper-faults.yaml")
    cfg = PlannerConfig(workers=1, seed=0)
    fleet = prepare(mission, plan(mission, cfg))
    conts = contingencies(mission, fleet.schedule, team_plan(fleet.net), cfg)
    start = fleet.schedule.task("stereo").start
    ctrl = Controller(fleet, contingencies=conts)
    w = Walker(ctrl)
    w.run(start - 1, dt=1.0)
    w.step(start - 1)  # b waits at the stereo start
    out = ctrl.observe(ComponentStatus(vehicle="b", service="cam_ir", ok=False, wall=1.0), start)
    assert records(out, "contingency")[0].data["event"] == "camera-loss@b"
    assert not kinds(out, RequestRepair), "prepared at planning time: no solving now"
    assert records(out, "plan")[0].data["version"] == 2
    # too late for the prepared plan: the stereo start has passed, so it is repaired instead
    ctrl2 = Controller(fleet, contingencies=conts)
    w2 = Walker(ctrl2)
    w2.run(start + 5, dt=1.0)
    out = ctrl2.observe(ComponentStatus(vehicle="b", service="cam_ir", ok=False, wall=1.0), start + 6)
    assert records(out, "contingency_stale") and kinds(out, RequestRepair)


def test_restore_after_a_crash_releases_a_vehicle_left_holding_and_retries_a_pending_repair(paper_plan):
    ctrl, _ = b_camera_lost(paper_plan)
    saved = saved_state(ctrl)
    assert saved["pending"]["failure"] == {
        "kind": "service_lost",
        "vehicle": "b",
        "service": "cam_ir",
        "task": "stereo",
    }
    assert saved["halted"] == ["a", "b"]
    # the crash came between firing the stereo start and releasing b: b still reports its hold
    t = next(t for t in ctrl.plan.transitions_of("b") if "stereo" in ctrl.plan.tasks_in(ctrl.plan.net.post(t)))
    current = {**saved["current"], "b": ctrl.plan.holds["b"][t]}
    again = Controller(paper_plan)
    out = restore(
        again,
        fired=saved["fired"],
        done=saved["done"],
        current=current,
        halted=saved["halted"],
        pending=saved["pending"],
        now=170.0,
    )
    assert SetCurrent(vehicle="b", seq=ctrl.plan.holds["b"][t] + 1, why=f"release {t} (fired before the crash)") in out
    req = kinds(out, RequestRepair)[0]
    assert req.failure.service == "cam_ir" and again.phase == "repairing" and again.stops.halted == {"a", "b"}
    out = again.repairs.repaired(
        req.event, paper_repair(schedule=eo_instead(paper_plan.schedule, 172.0), mission=paper_plan.mission), 172.0
    )
    assert {m.vehicle: m.mode for m in kinds(out, SetMode)} == {"a": "AUTO", "b": "AUTO"}


def test_a_task_waits_for_the_tasks_it_comes_after_even_when_its_vehicles_are_there(paper_plan):
    ctrl = Controller(paper_plan)
    w = Walker(ctrl)
    w.run(140.0, skip={"c"})  # c is slow: reach_ridge (before stereo) has not even begun
    t = next(t for t in ctrl.plan.net.transitions if "stereo" in ctrl.plan.tasks_in(ctrl.plan.net.post(t)))
    assert all(ctrl.progress.current[v] == ctrl.plan.holds[v][t] for v in ctrl.plan.net.transition(t).agents)
    w.apply(ctrl.tick(ctrl.plan.net.transition(t).time + 1, 0.0))
    assert t not in ctrl.progress.fired and "stereo" not in ctrl.progress.running
    w.run(500.0, start=ctrl.plan.net.transition(t).time + 2)
    assert ctrl.phase == "done"
    starts = {r.data["transition"]: r.time for r in records(w.log, "firing")}
    ends = [r.time for r in records(w.log, "firing") if "reach_ridge" in r.data["finished"]]
    assert starts[t] >= ends[0]


def _on_the_road_to_the_ridge(ctrl, w):
    """Put rover c on its way to the ridge (ArduPilot: current item = the waypoint it drives to)."""
    items = ctrl.plan.items["c"]
    ridge_seq = next(
        i
        for i, it in enumerate(items)
        if it.ref and it.ref.startswith("p:transit:c:1") and i + 1 < len(items) and items[i + 1].command == HOLD
    )
    w.apply(ctrl.observe(MissionCurrent(vehicle="c", seq=ridge_seq), 60.0))
    return ridge_seq


def test_a_rover_leaving_auto_by_itself_on_a_road_has_found_it_blocked(paper_plan):
    # ArduPilot Rover stops at a fence breach in HOLD (FENCE_ACTION 2) and says little more
    ctrl = Controller(paper_plan)
    w = Walker(ctrl)
    w.run(10.0)
    for v in "abcd":
        w.apply(ctrl.observe(Heartbeat(vehicle=v, wall=10.0, mode="AUTO", armed=True), 10.0))
    _on_the_road_to_the_ridge(ctrl, w)
    w.apply(ctrl.observe(StatusText(vehicle="c", text="Manual recovery started"), 61.0))
    out = ctrl.observe(Heartbeat(vehicle="c", wall=61.0, mode="HOLD", armed=True), 61.0)
    ev = records(out, "event")[0].data
    assert (ev["kind"], ev["vehicle"], ev["road"]) == ("road_blocked", "c", ["bridge", "ridge"])
    assert "left AUTO for HOLD by itself" in ev["detail"] and "Manual recovery started" in ev["detail"]
    assert kinds(out, RequestRepair)[0].failure.road == ("bridge", "ridge")


def test_a_mode_the_gcs_asked_for_is_no_event_and_a_copter_leaving_auto_is_out_of_the_plan(paper_plan):
    ctrl = Controller(paper_plan)
    w = Walker(ctrl)
    w.run(10.0)
    for v in "abcd":
        w.apply(ctrl.observe(Heartbeat(vehicle=v, wall=10.0, mode="AUTO", armed=True), 10.0))
    w.apply(ctrl.operator.abort("d", 20.0))  # the operator sends d home: its RTL is no surprise
    assert not records(ctrl.observe(Heartbeat(vehicle="d", wall=21.0, mode="RTL", armed=True), 21.0), "event")
    out = ctrl.observe(Heartbeat(vehicle="a", wall=22.0, mode="LAND", armed=True), 22.0)  # e.g. a failsafe
    ev = records(out, "event")[0].data
    assert (ev["kind"], ev["vehicle"]) == ("vehicle_lost", "a") and "left AUTO for LAND" in ev["detail"]
    # it is still heard: that is not "back", it stays out of the plan
    assert not records(ctrl.observe(Heartbeat(vehicle="a", wall=23.0, mode="LAND", armed=True), 23.0), "event")


def test_a_mission_ends_as_ardupilot_says_it(paper_plan):
    # Rover: mission_state COMPLETE on its last item; Copter: disarmed at its last item (landed), no
    # MISSION_ITEM_REACHED for the landing
    ctrl = Controller(paper_plan)
    w = Walker(ctrl)
    real_step = w.step

    def step(now, skip=()):
        out = []
        for v, seq in w.at.items():
            items = ctrl.plan.items[v]
            nxt = next((i for i in range(max(seq, 1), len(items)) if items[i].command == HOLD), None)
            if nxt is None and seq == len(items) - 1:
                kind = ctrl.mission.vehicles[v].kind
                if kind == "copter":  # landing on its last item, then it rewinds, then says it disarmed
                    out += ctrl.observe(MissionCurrent(vehicle=v, seq=seq), now)
                    out += ctrl.observe(MissionCurrent(vehicle=v, seq=1), now)
                    out += ctrl.observe(Heartbeat(vehicle=v, wall=now, mode="AUTO", armed=False), now)
                else:
                    out += ctrl.observe(MissionCurrent(vehicle=v, seq=seq, complete=True), now)
                skip = (*skip, v)
        w.apply(out)
        return out + real_step(now, skip)

    w.step = step
    last = {v: len(items) - 1 for v, items in ctrl.plan.items.items()}
    w.run(400.0)
    assert not [r for r in w.log if isinstance(r, Record) and r.kind == "event"]
    assert kinds(w.log, Finished)[0].status == "complete" and w.at == last


# -- evidence of work (issue 23, finding 2) ---------------------------------------------------------------


def test_a_photo_task_is_done_by_its_vehicle_s_photo_report_and_the_report_is_a_record(paper_plan):
    ctrl = Controller(paper_plan)
    assert ctrl.plan.photos["scout"] == {"a": "cam_ir"}
    w = Walker(ctrl)
    w.run(400.0)
    photos = records(w.log, "photo")
    assert {(r.data["vehicle"], r.data["task"]) for r in photos} >= {("a", "scout"), ("a", "stereo")}
    assert ctrl.phase == "done" and {"scout", "stereo"} <= ctrl.progress.done


def test_a_photo_task_without_its_photo_is_not_done_and_is_a_service_lost_after_its_window(paper_plan):
    # a's camera takes nothing (ArduPilot without a camera backend): today's GCS counted scout done
    ctrl = Controller(paper_plan)
    w = Walker(ctrl, blind=frozenset({"a"}))
    ended = None
    now = 0.0
    while now <= 400.0 and ctrl.phase == "executing":
        w.step(now)
        w.apply(ctrl.tick(now, wall=now))
        if ended is None and "scout" in ctrl.progress.unproven:
            ended = now
            assert "scout" not in ctrl.progress.done and "scout" not in ctrl.progress.running
        now += 1.0
    assert ended is not None, "scout's end fired"
    ev = records(w.log, "event")[0]
    assert (ev.data["kind"], ev.vehicle, ev.data["service"], ev.data["task"]) == (
        "service_lost",
        "a",
        "cam_ir",
        "scout",
    )
    assert "no photo from a for scout" in ev.data["detail"]
    assert ev.time == pytest.approx(ended + ctrl.config.monitor.grace + 1.0, abs=1.0)
    req = kinds(w.log, RequestRepair)[0]
    assert (req.failure.kind, req.failure.task) == ("service_lost", "scout") and "scout" not in req.state.done
    assert not records(w.log, "finished")


def test_a_photo_reported_after_its_task_ended_but_in_time_makes_it_done(paper_plan):
    ctrl = Controller(paper_plan)
    w = Walker(ctrl, blind=frozenset({"a"}))
    now = 0.0
    while "scout" not in ctrl.progress.unproven:
        w.step(now)
        w.apply(ctrl.tick(now, wall=now))
        now += 1.0
    out = ctrl.observe(PhotoTaken(vehicle="a", message="CAMERA_FEEDBACK"), now)
    assert [(r.data["task"], r.data["done"]) for r in records(out, "photo")] == [("scout", True)]
    assert "scout" in ctrl.progress.done and not ctrl.progress.unproven
    assert not records(ctrl.tick(now + 60.0, wall=now + 60.0), "event")


def test_a_vehicle_disarmed_by_itself_mid_mission_is_lost_to_the_plan_once_and_repaired(paper_plan):
    # issue 24, item 7: a copter that disarmed itself right after arming had been silence until --max-seconds
    ctrl = Controller(paper_plan)
    w = Walker(ctrl)
    w.run(10.0)
    for v in "abcd":
        w.apply(ctrl.observe(Heartbeat(vehicle=v, wall=10.0, mode="AUTO", armed=True), 10.0))
    assert ctrl.plan.items["a"] and w.at["a"] < len(ctrl.plan.items["a"]) - 1
    out = ctrl.observe(Heartbeat(vehicle="a", wall=12.0, mode="AUTO", armed=False), 12.0)
    (ev,) = records(out, "event")
    assert (ev.data["kind"], ev.data["vehicle"]) == ("vehicle_lost", "a")
    assert ev.data["detail"].startswith(f"disarmed by itself at item {w.at['a']} of ")
    assert kinds(out, RequestRepair)[0].failure.vehicle == "a"
    assert "a" in ctrl.progress.lost
    # still heard disarmed, or leaving AUTO as it disarms: the same event, not another
    assert not records(ctrl.observe(Heartbeat(vehicle="a", wall=13.0, mode="LAND", armed=False), 13.0), "event")


def test_a_vehicle_in_auto_not_yet_armed_is_no_event(paper_plan):
    # ArduRover SITL reports AUTO, disarmed, between the start sequence's mode change and its arming: not a
    # vehicle that disarmed itself (the mixed PX4 + ArduRover SITL run lost its rover to this at 0.002 s)
    ctrl = Controller(paper_plan)
    Walker(ctrl).run(1.0)
    assert not records(ctrl.observe(Heartbeat(vehicle="c", wall=1.0, mode="AUTO", armed=False), 1.0), "event")
    assert "c" not in ctrl.progress.lost


def test_an_operators_disarm_is_no_event(paper_plan):
    ctrl = Controller(paper_plan)
    w = Walker(ctrl)
    w.run(10.0)
    for v in "abcd":
        w.apply(ctrl.observe(Heartbeat(vehicle=v, wall=10.0, mode="AUTO", armed=True), 10.0))
    w.apply(ctrl.operator.operator_safety(["c"], "disarm", {}, 20.0))
    assert not records(ctrl.observe(Heartbeat(vehicle="c", wall=21.0, mode="AUTO", armed=False), 21.0), "event")


def test_a_photo_that_makes_its_task_done_is_in_the_journal_s_state_and_a_resume_keeps_the_evidence(
    paper_plan, tmp_path
):
    # issue 23, finding 7: the `resumed` record said `done: []`; the state was saved on firings only, and
    # without the photos, so a task made done by its photo (after its end fired) was lost by a resume
    from gcs.execution.journal import Journal
    from gcs.execution.recorder import Recorder

    ctrl = Controller(paper_plan)
    journal = Journal(tmp_path / "j.db")
    journal.begin("m.yaml", 0.0, 1.0)
    rec = Recorder(lambda r: None, journal, lambda: ctrl)
    rec.journaling = True
    w = Walker(ctrl, blind=frozenset({"a"}))
    now = 0.0
    while "scout" not in ctrl.progress.unproven:
        rec.take(w.step(now))  # the walker applies the actions; the recorder journals the records among them
        w.apply(rec.take(ctrl.tick(now, wall=now)))
        now += 1.0
    state = journal.state()
    assert "scout" in state["unproven"] and "scout" not in state["done"]
    rec.take(ctrl.observe(PhotoTaken(vehicle="a", message="CAMERA_FEEDBACK"), now))
    state = journal.state()
    assert "scout" in state["done"] and not state["unproven"]
    # a task ended without its photo is still awaited after a resume (its photo makes it done then)
    again = Controller(paper_plan)
    restore(again, fired=state["fired"], done=[], current=state["current"], unproven={"scout": now})
    out = again.observe(PhotoTaken(vehicle="a", message="CAMERA_FEEDBACK"), now + 1)
    assert [(r.data["task"], r.data["done"]) for r in records(out, "photo")] == [("scout", True)]
    assert "scout" in again.progress.done


def _released_late(paper_plan, arrive: float) -> tuple[Controller, list, float]:
    """Every vehicle released from its start 30 s late (the GCS busy); each reaches its next hold at `arrive`.
    Returns the controller, the late events up to 120 s (before its next task) and scout's planned start."""
    ctrl = Controller(paper_plan, config=ControlConfig(monitor=MonitorConfig(late_after=12.0)))
    w = Walker(ctrl)
    w.step(30.0)  # at their first holds 30 s after the plan's 0: the start transitions fire then
    assert all(w == 30.0 for t, w in ctrl.progress.fired.items()) and ctrl.progress.fired
    t = next(t for t in ctrl.plan.transitions_of("a") if "scout" in ctrl.plan.tasks_in(ctrl.plan.net.post(t)))
    now = 31.0
    while now <= 120.0:
        if now == arrive:
            w.step(now)
        w.apply(ctrl.tick(now, wall=now))
        now += 1.0
    return ctrl, [r for r in records(w.log, "event") if r.data["kind"] == "late"], ctrl.plan.net.transition(t).time


def test_late_after_counts_from_the_vehicle_s_own_release_not_the_plan_s_clock(paper_plan):
    # issue 23, finding 9: a release the GCS gave late (a loaded machine, 0.6 wall s at 20x) made a vehicle
    # on time for its own leg "late" by --late-after, so that a test's first diagnosis depended on the machine
    ctrl, late, scout = _released_late(paper_plan, arrive=30.0 + 49.0 + 5.0)
    assert scout == 49.0 and not late, [r.data["detail"] for r in late]
    # a vehicle late on its own leg still is: scout's start released 30 s late, a not there 12 s after that
    ctrl, late, _ = _released_late(paper_plan, arrive=-1.0)
    first = late[0]
    assert (first.vehicle, first.data["task"]) == ("a", "scout"), first.data
    assert first.time == pytest.approx(30.0 + scout + 12.0 + ctrl.config.monitor.grace, abs=1.5)
