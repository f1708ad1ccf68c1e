"""The paper's repair cases on the bundled missions: which level repairs, what changes, what does not."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from missions import load_mission
from missions.errors import PlanningError
from missions.model import Mission
from missions.net.build import build_net
from missions.net.hierarchy import team_plan
from missions.planner import PlannerConfig, plan
from missions.repair import (
    ExecutionState,
    Failure,
    RepairError,
    RepairResult,
    apply_failure,
    contingencies,
    repair,
    replan_from_scratch,
    state_at,
)
from missions.schedule import Schedule
from tests.conftest import EXAMPLES
from tests.plan_checker import check

CONFIG = PlannerConfig(workers=1, seed=0, time_limit=60.0)  # generous: see test_repair_properties


@pytest.fixture(scope="module")
def survey():
    """paper-repair.yaml: its mission, first plan and team plan."""
    m = load_mission(EXAMPLES / "paper-repair.yaml")
    s = plan(m, CONFIG)
    return m, s, team_plan(build_net(s, m))


@pytest.fixture(scope="module")
def paper():
    m = load_mission(EXAMPLES / "paper.yaml")
    s = plan(m, CONFIG)
    return m, s, team_plan(build_net(s, m))


def restored(result: RepairResult, original: Mission) -> Mission:
    """The repaired mission with the failed services back and the roads open again, so executed tasks check too.

    (The tests check separately that nothing after the failure uses what failed.)
    """
    vehicles = {n: replace(v, services=original.vehicles[n].services) for n, v in result.mission.vehicles.items()}
    return replace(result.mission, vehicles=vehicles, map=replace(result.mission.map, blocked=original.map.blocked))


def own_plan(s: Schedule, v: str) -> tuple:
    tasks = sorted(
        (t.task, t.recipe, t.start, t.end, t.at, sorted(t.agents[v].items())) for t in s.tasks if v in t.agents
    )
    legs = [(leg.origin, leg.to, leg.start, leg.end, leg.path) for leg in s.travel if leg.agent == v]
    return tuple(tasks), tuple(legs)


def assert_outside_untouched(before: Schedule, result: RepairResult, lost: str | None = None) -> None:
    assert set(result.changed_vehicles) <= set(result.scope_vehicles)
    for v in result.mission.vehicles:
        if v not in result.changed_vehicles and v != lost:
            assert own_plan(before, v) == own_plan(result.schedule, v), v


def test_case1_ir_camera_lost_during_picture_is_repaired_by_the_eo_recipe_at_the_lowest_level(survey):
    m, s, team = survey
    picture = s.task("picture")
    assert (picture.recipe, set(picture.agents)) == ("picture-ir", {"d"})
    state = state_at(s, picture.start + 5)
    r = repair(m, s, team, Failure(kind="service_lost", vehicle="d", service="cam_ir", task="picture"), state, CONFIG)
    assert r.node == "p:picture" and r.level == team.node("p:picture").depth
    assert [a[0] for a in r.attempts] == ["p:picture"]
    new = r.schedule.task("picture")
    assert new.recipe == "picture-eo" and new.agents == {"d": {"cam_eo": 1}}
    assert new.start >= state.now  # restarted, not resumed
    assert r.changed_vehicles == ("d",)
    assert r.schedule.task("rendezvous") == s.task("rendezvous")
    assert_outside_untouched(s, r)
    assert check(r.mission, r.schedule) == []
    assert "cam_ir" not in r.mission.vehicles["d"].services


def test_case2_late_vehicle_misses_its_window_and_the_subteam_switches_recipe(survey):
    m, s, team = survey
    align = s.task("align")
    assert align.recipe == "theodolite" and set(align.agents) == {"c", "d"}
    # c is only 200 m down the road to the ford at 100 s: it cannot start by the window's 120 s
    (fx, fy) = m.map.points["ford"]
    u = 200 / math.hypot(fx, fy)
    now = 100.0
    base = state_at(s, now)
    state = ExecutionState(
        now=now, done=base.done - {"align"}, running=base.running - {"align"}, positions={"c": (fx * u, fy * u)}
    )
    r = repair(m, s, team, Failure(kind="late", vehicle="c", task="align"), state, CONFIG)
    assert r.node == "p:align" and r.level == team.node("p:align").depth
    new = r.schedule.task("align")
    assert new.recipe == "gnss-align" and set(new.agents) == {"d"}
    assert new.start >= now
    assert r.schedule.task("rendezvous") == s.task("rendezvous")  # later tasks unaffected
    assert r.changed_vehicles == ("c", "d")
    assert_outside_untouched(s, r)
    assert check(r.mission, r.schedule) == []
    # c drives on from where it is: its dispatch starts at its temporary point
    c_legs = [leg for leg in r.schedule.travel if leg.agent == "c" and leg.start >= now - 1]
    assert c_legs and c_legs[0].origin.startswith("@c") and c_legs[-1].to == "goal"


def test_vehicle_lost_its_tasks_are_reallocated(survey):
    m, s, team = survey
    stereo = s.task("stereo")
    lost = sorted(stereo.agents)[0]
    now = stereo.start + 10
    r = repair(m, s, team, Failure(kind="vehicle_lost", vehicle=lost), state_at(s, now), CONFIG)
    for t in r.schedule.tasks:
        if t.end > now:
            assert lost not in t.agents, t
    assert r.schedule.task("stereo").start >= now
    assert lost not in r.changed_vehicles and lost not in r.scope_vehicles
    assert_outside_untouched(s, r, lost=lost)
    assert check(restored(r, m), r.schedule) == []
    assert r.mission.vehicles[lost].services == {}


def test_ir_lost_on_the_paper_mission_climbs_the_hierarchy(paper):
    m, s, team = paper
    scout = s.task("scout")
    assert "cam_ir" in scout.agents["a"]
    now = scout.start + 5
    r = repair(
        m, s, team, Failure(kind="service_lost", vehicle="a", service="cam_ir", task="scout"), state_at(s, now), CONFIG
    )
    statuses = [a[1] for a in r.attempts]
    assert len(statuses) >= 2 and statuses[-1] in ("optimal", "feasible")
    assert all(st == "infeasible" for st in statuses[:-1])
    depths = [team.node(a[0]).depth for a in r.attempts]
    assert depths == sorted(depths, reverse=True)  # lowest first, climbing
    for t in r.schedule.tasks:
        if t.end > now:
            assert "cam_ir" not in t.agents.get("a", {})
    assert check(r.mission, r.schedule) == []


def test_road_blocked_reroutes_the_rovers(paper):
    m, s, team = paper
    now = 20.0
    r = repair(m, s, team, Failure(kind="road_blocked", road=("bridge", "ridge")), state_at(s, now), CONFIG)
    assert {"c", "d"} <= set(r.changed_vehicles)
    for leg in r.schedule.travel:
        if leg.agent in ("c", "d") and leg.end > now:
            assert not any({a, b} == {"bridge", "ridge"} for a, b in zip(leg.path, leg.path[1:], strict=False))
    assert ("bridge", "ridge") in r.mission.map.blocked
    assert check(r.mission, r.schedule) == []


def test_from_scratch_is_the_baseline_and_local_is_no_better(survey):
    m, s, team = survey
    failure = Failure(kind="service_lost", vehicle="d", service="cam_ir", task="picture")
    state = state_at(s, s.task("picture").start + 5)
    local = repair(m, s, team, failure, state, CONFIG)
    scratch = replan_from_scratch(m, s, failure, state, CONFIG)
    assert (scratch.level, scratch.node) == (-1, "")
    assert check(scratch.mission, scratch.schedule) == []
    assert scratch.schedule.status == "optimal"
    assert scratch.schedule.objective <= local.schedule.objective + 1e-6
    assert set(scratch.scope_tasks) >= set(local.scope_tasks)


def test_executed_tasks_keep_their_entries(survey):
    m, s, team = survey
    now = s.task("align").end + 1
    state = state_at(s, now)
    r = repair(m, s, team, Failure(kind="vehicle_lost", vehicle="a"), state, CONFIG)
    for name in state.done:
        assert r.schedule.task(name) == s.task(name)


def test_a_failure_that_hits_nothing_changes_nothing(survey):
    m, s, team = survey
    now = s.task("picture").end + 1  # d's IR camera is not needed any more
    r = repair(m, s, team, Failure(kind="service_lost", vehicle="d", service="cam_ir"), state_at(s, now), CONFIG)
    assert r.schedule is s and r.changed_vehicles == () and r.changed_tasks == () and r.attempts == ()


def test_contingency_for_the_identified_ir_loss(survey):
    m, s, team = survey
    plans = contingencies(m, s, team, CONFIG)
    assert set(plans) == {"ir-loss", "ir-loss@d"}
    r = plans["ir-loss"]
    assert r.schedule.task("picture").recipe == "picture-eo" and r.changed_vehicles == ("d",)


def test_whole_team_failure_raises_planning_error(paper):
    m, s, team = paper
    with pytest.raises(PlanningError, match="even with the whole team"):
        repair(m, s, team, Failure(kind="vehicle_lost", vehicle="a"), state_at(s, 100.0), CONFIG)


@pytest.mark.parametrize(
    "failure, words",
    [
        (Failure(kind="vehicle_lost", vehicle="zz"), "vehicle 'zz'"),
        (Failure(kind="vehicle_lost"), "needs its vehicle"),
        (Failure(kind="road_blocked", road=("base", "goal")), "no road base-goal"),
        (Failure(kind="late", task="nope"), "task 'nope'"),
        (Failure(kind="melted", vehicle="a"), "unknown failure kind"),  # type: ignore[arg-type]
    ],
)
def test_bad_failures_are_refused_clearly(paper, failure, words):
    m, _, _ = paper
    with pytest.raises(RepairError, match=words):
        apply_failure(m, failure)
