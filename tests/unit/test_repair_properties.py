"""Property: on random small missions and random failures, a repaired plan holds and leaves outside vehicles alone."""

from __future__ import annotations

import math
from dataclasses import replace

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from missions.benchmarks.repair_cases import generate
from missions.errors import PlanningError
from missions.net.build import build_net
from missions.net.hierarchy import team_plan
from missions.planner import PlannerConfig, plan
from missions.repair import ExecutionState, Failure, repair, replan_from_scratch, state_at
from missions.repair.subproblem import locate
from tests.plan_checker import check
from tests.unit.test_repair_paper import own_plan, restored

# generous: the cases solve in milliseconds; a wall-clock limit only bites on a starved machine,
# and then local repair and the baseline could disagree for want of time, not of logic
CONFIG = PlannerConfig(workers=1, seed=0, time_limit=60.0)
KINDS = ("vehicle_lost", "service_lost", "late", "road_blocked", "battery_low", "task_failed")


@st.composite
def situations(draw):
    case = generate(draw(st.integers(8, 14)), draw(st.integers(1, 10_000)))
    m, s = case.mission, case.witness
    if draw(st.booleans()):
        s = plan(m, CONFIG, hint=s)
    now = round(draw(st.floats(0.05, 0.9)) * s.makespan, 1)
    state = state_at(s, now)
    ahead = [t for t in s.tasks if t.end > now]
    kind = draw(st.sampled_from(KINDS))
    pick = draw(st.randoms(use_true_random=False))
    if not ahead:
        kind = "vehicle_lost"
        ahead = list(s.tasks)
    if kind == "vehicle_lost":
        return m, s, Failure(kind=kind, vehicle=pick.choice(sorted({a for t in ahead for a in t.agents}))), state
    if kind == "service_lost":
        v, service = pick.choice(sorted({(a, x) for t in ahead for a, u in t.agents.items() for x in u}))
        return m, s, Failure(kind=kind, vehicle=v, service=service), state
    if kind == "battery_low":
        return m, s, Failure(kind=kind, vehicle=pick.choice(sorted({a for t in ahead for a in t.agents}))), state
    if kind == "task_failed":
        running = sorted(state.running) or [t.task for t in ahead]
        return m, s, Failure(kind=kind, task=pick.choice(running)), state
    if kind == "road_blocked":
        used = sorted(
            {
                tuple(sorted(p))
                for leg in s.travel
                if leg.end > now and m.vehicles[leg.agent].kind == "rover"
                for p in zip(leg.path, leg.path[1:], strict=False)
            }
        )
        road = pick.choice(used or [(r.a, r.b) for r in m.map.roads])
        return m, s, Failure(kind=kind, road=road), state
    upcoming = sorted((t for t in s.tasks if t.start > now), key=lambda t: t.start) or [
        max(s.tasks, key=lambda t: t.start)
    ]
    task = upcoming[0]
    v = pick.choice(sorted(task.agents))
    when = task.start + 1.0
    where = locate(m, s, v, max(0.0, when - pick.uniform(20.0, 120.0)), at_point={}, positions={})
    xy = where.xy if where.point is None else m.map.points[where.point]
    base = state_at(s, when)
    state = ExecutionState(now=when, done=base.done, running=base.running - {task.task}, positions={v: xy})
    return m, s, Failure(kind="late", vehicle=v, task=task.task), state


@settings(max_examples=30, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(situations())
def test_repaired_plans_hold_and_outside_vehicles_keep_their_plans(situation):
    m, s, failure, state = situation
    team = team_plan(build_net(s, m))
    try:
        r = repair(m, s, team, failure, state, CONFIG)
    except PlanningError:
        # climbing ends with the whole team, which is what the baseline solves too
        try:
            replan_from_scratch(m, s, failure, state, CONFIG)
        except PlanningError:
            return
        raise AssertionError("local repair failed where replanning from scratch succeeded") from None
    assert check(restored(r, m), r.schedule) == []
    lost = failure.vehicle if failure.kind == "vehicle_lost" else None
    for name in state.done:
        assert r.schedule.task(name) == s.task(name)
    for t in r.schedule.tasks:
        if t.task in state.done:
            continue
        assert lost not in t.agents
        if failure.kind == "service_lost":
            assert failure.service not in t.agents.get(failure.vehicle, {})
    closed = {frozenset(b) for b in r.mission.map.blocked}
    for leg in r.schedule.travel:
        if leg.start >= math.floor(state.now) and m.vehicles[leg.agent].kind == "rover":
            assert not any(frozenset(p) in closed for p in zip(leg.path, leg.path[1:], strict=False)), leg
    assert set(r.changed_vehicles) <= set(r.scope_vehicles)
    assert set(r.changed_tasks) <= set(r.scope_tasks)
    for v in m.vehicles:
        if v not in r.changed_vehicles and v != lost:
            assert own_plan(s, v) == own_plan(r.schedule, v), v
    for name in r.changed_tasks:
        if name in {t.task for t in r.schedule.tasks}:
            assert r.schedule.task(name).start >= math.floor(state.now)
    if failure.kind == "battery_low":
        for t in r.schedule.tasks:
            if t.task not in state.done and t.task not in state.running and failure.vehicle in t.agents:
                tracked = set(m.vehicles[failure.vehicle].consumables)
                assert not tracked & set(m.tasks[t.task].recipe(t.recipe).consumes), t
    if r.attempts and r.node != team.root:
        assert set(r.scope_vehicles) <= set(team.node(r.node).agents)


@settings(max_examples=15, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(situations())
def test_replans_from_scratch_hold_and_keep_what_carries_on(situation):
    # the baseline frees vehicles at the end of their running tasks instead of anchoring them: still exact
    m, s, failure, state = situation
    try:
        r = replan_from_scratch(m, s, failure, state, CONFIG)
    except PlanningError:
        return
    assert check(restored(r, m), r.schedule) == []
    lost = failure.vehicle if failure.kind == "vehicle_lost" else None
    for name in state.done | (state.running - set(r.scope_tasks)):
        assert r.schedule.task(name) == s.task(name)
    assert all(lost not in t.agents for t in r.schedule.tasks if t.task not in state.done)


def test_state_at_and_a_vehicle_between_points():
    case = generate(12, 3)
    m, s = case.mission, case.witness
    leg = max(s.travel, key=lambda leg: leg.end - leg.start)
    assert leg.end - leg.start > 10
    mid = (leg.start + leg.end) / 2
    where = locate(m, s, leg.agent, mid, at_point={}, positions={})
    assert where.point is None and where.segment is not None
    assert locate(m, s, leg.agent, mid, at_point={leg.agent: "r0d"}, positions={}).point == "r0d"
    state = state_at(s, mid)
    assert all(s.task(t).end <= mid for t in state.done)
    assert all(s.task(t).start <= mid < s.task(t).end for t in state.running)
    assert replace(state, now=0.0).now == 0.0
