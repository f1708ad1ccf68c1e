"""The operator's replan is the operator asking (failure kind operator_replan), not a faked "late" failure:
its scope is what the operator named (a task, a vehicle, a subteam) or the whole team."""

from __future__ import annotations

import asyncio
import time

import pytest

from gcs.execution import records
from gcs.execution.controller import Controller
from gcs.execution.diagnosis import operator_failure
from gcs.execution.repairing import ExecutionState, Failure, repair, replan_from_scratch
from gcs.execution.runner import RunConfig, Runner
from gcs.execution.signals import Upload
from gcs.fleetplan import prepare
from missions.planner import PlannerConfig, plan
from missions.repair import RepairError, apply_failure

CFG = PlannerConfig(workers=1, seed=0, time_limit=20.0)


@pytest.fixture(scope="module")
def paper_plan(paper_mission):
    return prepare(paper_mission, plan(paper_mission, CFG))


def test_the_replan_scope_is_what_the_operator_named(paper_plan):
    ctrl = Controller(paper_plan)
    ctrl.progress.done.add("scout")
    whole = operator_failure(ctrl.plan, ctrl.progress, None)
    assert (whole.kind, whole.scope, whole.task, whole.vehicle) == ("operator_replan", (), None, None)
    assert operator_failure(ctrl.plan, ctrl.progress, "relay").scope == ("relay",)
    assert operator_failure(ctrl.plan, ctrl.progress, "scout").scope == ()  # done: nothing left of it
    assert operator_failure(ctrl.plan, ctrl.progress, "a").scope == ("rendezvous", "stereo")  # scout is done
    assert operator_failure(ctrl.plan, ctrl.progress, "AB").scope == ("reach_ridge", "rendezvous")
    assert operator_failure(ctrl.plan, ctrl.progress, ["relay", "b"]).scope == ("relay", "rendezvous", "stereo")
    with pytest.raises(KeyError, match="no task, vehicle or subteam 'zz'"):
        operator_failure(ctrl.plan, ctrl.progress, "zz")


def test_missions_repair_takes_the_operators_replan_as_its_own_kind(paper_mission, paper_plan):
    state = ExecutionState(now=0.0)
    asked = Failure(kind="operator_replan", scope=("reach_ridge",))
    assert apply_failure(paper_mission, asked) is paper_mission  # nothing failed: the mission is as it was
    team = Controller(paper_plan).plan.team
    local = repair(paper_mission, paper_plan.schedule, team, asked, state, CFG)
    # a local repair from the lowest node holding the task (the rovers' subteam), not the whole team
    assert local.level > 0 and "reach_ridge" in local.scope_tasks
    assert set(local.scope_vehicles) <= {"c", "d"} and "scout" not in local.scope_tasks
    whole = replan_from_scratch(paper_mission, paper_plan.schedule, Failure(kind="operator_replan"), state, CFG)
    assert whole.level == -1 and set(whole.scope_tasks) == set(paper_mission.tasks)
    # a task under way carries on: the operator's replan re-solves only what has not begun
    running = ExecutionState(now=55.0, running=frozenset({"scout"}))
    later = replan_from_scratch(paper_mission, paper_plan.schedule, Failure(kind="operator_replan"), running, CFG)
    assert "scout" not in later.scope_tasks and set(later.scope_tasks) == set(paper_mission.tasks) - {"scout"}
    scout = next(t for t in later.schedule.tasks if t.task == "scout")
    assert (scout.start, sorted(scout.agents)) == (49.0, ["a"])
    with pytest.raises(RepairError, match="does not list: nowhere"):
        apply_failure(paper_mission, Failure(kind="operator_replan", scope=("nowhere",)))


def test_the_runners_replan_records_its_scope_and_adopts_without_a_failure(paper_plan):
    out: list[records.Record] = []
    runner = Runner(paper_plan.mission, paper_plan, RunConfig(planner=CFG), emit=out.append)

    async def go() -> tuple[bool, bool, bool]:
        runner.controller = ctrl = Controller(paper_plan)
        runner.dispatcher.queues.update({v: asyncio.Queue() for v in paper_plan.mission.vehicles})
        named = await runner.replan(who="AB")
        unknown_refused = False
        try:
            await runner.replan(who="zz")
        except KeyError:
            unknown_refused = True
        whole = await runner.replan()
        assert not ctrl.failures  # the operator asking is no failure of the mission
        return named, unknown_refused, whole

    named, unknown_refused, whole = asyncio.run(go())
    assert named and unknown_refused and whole
    asked = [r for r in out if isinstance(r, records.ReplanRequested)]
    assert [(r.why, r.scope) for r in asked] == [
        ("operator replan", ["reach_ridge", "rendezvous"]),
        ("operator replan", None),
    ]
    assert asked[0].to_json()["scope"] == ["reach_ridge", "rendezvous"] and "scope" not in asked[1].to_json()
    plans = [r for r in out if isinstance(r, records.AdoptedPlan)]
    assert [(p.version, p.why, p.event) for p in plans] == [(2, "operator replan", None), (3, "operator replan", None)]
    queued = [q.get_nowait() for q in runner.dispatcher.queues.values() for _ in range(q.qsize())]
    uploaded = {a.vehicle for a in queued if isinstance(a, Upload)}  # only the vehicles whose items changed
    assert uploaded == set(plans[0].uploaded) | set(plans[1].uploaded)


def test_the_contingencies_are_solved_off_the_runs_loop_and_as_they_are_inline(paper_plan):
    from gcs.execution import repairing
    from missions.net.hierarchy import team_plan

    runner = Runner(paper_plan.mission, paper_plan, RunConfig(planner=CFG), emit=lambda r: None)
    ticks: list[float] = []

    async def go():
        async def ticker() -> None:
            while True:
                ticks.append(time.monotonic())
                await asyncio.sleep(0.005)

        beat = asyncio.get_running_loop().create_task(ticker())
        await asyncio.sleep(0.01)
        began = time.monotonic()
        ctrl = await runner.starter.fresh()
        ended = time.monotonic()
        beat.cancel()
        return ctrl, began, ended

    ctrl, began, ended = asyncio.run(go())
    during = [t for t in ticks if began < t < ended]
    # the loop went on while CP-SAT solved: no gap between its beats near the length of the solve
    gaps = [b - a for a, b in zip([began, *during], [*during, ended], strict=True)]
    # (inline, the loop beats not at all while it solves: no beat in between, one gap as long as the solve)
    assert len(during) >= 3 and max(gaps) < (ended - began) / 2, (ended - began, max(gaps), len(during))
    inline = repairing.contingencies(paper_plan.mission, paper_plan.schedule, team_plan(paper_plan.net), CFG)
    assert set(ctrl.reactions.contingencies) == set(inline) != set()
    for k, result in inline.items():
        assert untimed(ctrl.reactions.contingencies[k].schedule) == untimed(result.schedule), k


def untimed(schedule) -> dict:
    """A schedule's JSON but the times the solve took."""
    out = schedule.to_dict()
    out.pop("solve_seconds")
    out["stats"] = {k: v for k, v in out.get("stats", {}).items() if not k.endswith("seconds")}
    return out
