"""RepairPolicy: a poor local repair tries its parents and adopts one only when it is clearly better;
the from-scratch baseline's sub-problem keeps the planner's greedy start (no anchors, tasks by urgency)."""

from __future__ import annotations

from dataclasses import replace

import pytest

from missions.benchmarks.repair_cases import generate
from missions.net.build import build_net
from missions.net.hierarchy import team_plan
from missions.planner import PlannerConfig
from missions.repair import PAPER, Failure, RepairPolicy, repair, replan_from_scratch, state_at
from missions.repair.subproblem import ANCHOR_RECIPE, build
from tests.plan_checker import check
from tests.unit.test_repair_paper import own_plan, restored

# generous: these solve to optimality in well under a second, so the outcome does not depend on the load
CONFIG = PlannerConfig(workers=1, seed=0, time_limit=60.0)
WIDE = RepairPolicy(widen_time_limit=60.0)
NOW = 60.0


@pytest.fixture(scope="module")
def case():
    """A 20-task generated mission, its witness plan (deliberately not optimal) and its team plan."""
    c = generate(20, 1)
    return c.mission, c.witness, team_plan(build_net(c.witness, c.mission))


def test_a_poor_local_repair_widens_and_adopts_the_parent_only_because_it_is_better(case):
    m, s, team = case
    failure, state = Failure(kind="vehicle_lost", vehicle="r0uav1"), state_at(s, NOW)
    paper = repair(m, s, team, failure, state, CONFIG, PAPER)
    assert paper.widened == ()
    assert paper.schedule.objective > s.objective * (1 + WIDE.widen_if_worse)  # poor: the trigger holds
    wide = repair(m, s, team, failure, state, CONFIG, WIDE)
    assert [a[:2] for a in wide.attempts] == [a[:2] for a in paper.attempts]  # the climb on failure is the paper's
    assert wide.widened and wide.widened[-1][4], wide.widened
    assert wide.node == wide.widened[-1][0] and wide.node in team.ancestors(paper.node)
    gain = (paper.schedule.objective - wide.schedule.objective) / abs(wide.schedule.objective)
    assert gain > WIDE.adopt_if_better
    assert set(wide.scope_vehicles) >= set(paper.scope_vehicles)
    assert set(wide.changed_vehicles) <= set(wide.scope_vehicles)
    for v in m.vehicles:
        if v not in wide.changed_vehicles and v != "r0uav1":
            assert own_plan(s, v) == own_plan(wide.schedule, v), v
    assert check(restored(wide, m), wide.schedule) == []
    assert all("r0uav1" not in t.agents for t in wide.schedule.tasks if t.end > NOW)


def test_locality_wins_when_the_wider_plan_is_not_better_by_the_threshold(case):
    m, s, team = case
    failure, state = Failure(kind="vehicle_lost", vehicle="r0uav1"), state_at(s, NOW)
    paper = repair(m, s, team, failure, state, CONFIG, PAPER)
    picky = repair(m, s, team, failure, state, CONFIG, replace(WIDE, adopt_if_better=10.0))
    assert picky.widened and not any(w[4] for w in picky.widened)
    assert (picky.node, picky.changed_vehicles) == (paper.node, paper.changed_vehicles)
    assert picky.schedule.tasks == paper.schedule.tasks and picky.schedule.travel == paper.schedule.travel
    assert picky.seconds >= sum(w[2] for w in picky.widened)


def test_a_repair_that_loses_little_is_not_widened(case):
    m, s, team = case
    failure, state = Failure(kind="vehicle_lost", vehicle="r1uav1"), state_at(s, NOW)
    r = repair(m, s, team, failure, state, CONFIG, WIDE)
    assert r.schedule.objective <= s.objective * (1 + WIDE.widen_if_worse)
    assert r.widened == ()


def test_from_scratch_frees_one_thing_at_a_time_vehicles_when_their_running_task_ends(case):
    m, s, _ = case
    running = next(t for t in s.tasks if t.start < NOW < t.end and t.at is not None)
    state = state_at(s, NOW)
    scope = set(m.tasks) - state.done - state.running
    kept = {t.task: t for t in s.tasks if t.task not in scope}
    crew = sorted(m.vehicles)
    args = dict(
        scope_tasks=scope,
        scope_vehicles=crew,
        kept=kept,
        done=state.done,
        now=NOW,
        start={v: (m.vehicles[v].start, NOW) for v in crew},
        budget={v: m.vehicles[v].consumables for v in crew},
        services={v: m.vehicles[v].services for v in crew},
    )
    held = build(m, s, **args)
    assert running.task in held.anchors and held.mission.tasks[running.task].recipes[0].name == ANCHOR_RECIPE
    freed = build(m, s, **args, release=True)
    assert freed.boundary.fixed == () and freed.anchors == frozenset()
    for v in running.agents:
        assert freed.boundary.vehicle_at[v] == (running.at, running.end)
    order = list(freed.mission.tasks)
    for i, name in enumerate(order):  # predecessors first: the planner's greedy start takes them in this order
        assert all(order.index(p) < i for p in freed.mission.tasks[name].after)


def test_from_scratch_holds_and_is_no_worse_than_the_paper_repair(case):
    m, s, team = case
    failure, state = Failure(kind="vehicle_lost", vehicle="r0uav2"), state_at(s, NOW)
    scratch = replan_from_scratch(m, s, failure, state, CONFIG)
    assert scratch.schedule.status == "optimal"
    assert check(restored(scratch, m), scratch.schedule) == []
    for name in state.running:
        if "r0uav2" not in s.task(name).agents:
            assert scratch.schedule.task(name) == s.task(name)  # carrying on
    assert scratch.schedule.objective <= repair(m, s, team, failure, state, CONFIG, PAPER).schedule.objective + 1e-6


def test_a_still_poor_repair_borrows_the_nearest_vehicles_of_other_subteams_their_tasks_kept():
    c = generate(60, 1)  # six regions on a ring: r0's neighbours are r1 and r5
    m, s = c.mission, c.witness
    team = team_plan(build_net(s, m))
    failure, state = Failure(kind="vehicle_lost", vehicle="r0uav1"), state_at(s, NOW)
    paper = repair(m, s, team, failure, state, CONFIG, PAPER)
    assert paper.widened == () and set(paper.scope_vehicles) == {"r0uav2", "r0ugv"}
    # always try, always adopt: what is borrowed and what the lenders keep is what is under test
    eager = RepairPolicy(widen_levels=0, borrow=3, widen_if_worse=-1.0, adopt_if_better=-1.0, widen_time_limit=60.0)
    lent = repair(m, s, team, failure, state, CONFIG, replace(eager, borrow_teams=False))
    assert len(lent.widened) == 1 and lent.widened[0][0] == paper.node and lent.widened[0][4]
    lenders = set(lent.scope_vehicles) - set(paper.scope_vehicles)
    assert len(lenders) == 3 and all(v[:2] in ("r1", "r5") for v in lenders), lenders
    assert set(lent.scope_tasks) == set(paper.scope_tasks)
    for v in lenders:  # a lender's own tasks stay as they were
        mine = {t.task: t for t in s.tasks if v in t.agents and t.end > NOW}
        assert all(
            lent.schedule.task(n).agents[v] == t.agents[v] and lent.schedule.task(n).start == t.start
            for n, t in mine.items()
        )
    assert check(restored(lent, m), lent.schedule) == []
    # then the lenders' subteams join, their tasks free to move: the neighbouring regions' whole teams
    joined = repair(m, s, team, failure, state, CONFIG, eager)
    assert len(joined.widened) == 2 and joined.widened[-1][4]
    assert {v[:2] for v in joined.scope_vehicles} <= {"r0", "r1", "r5"} and set(joined.scope_vehicles) >= lenders
    assert set(joined.scope_tasks) > set(paper.scope_tasks)
    assert set(joined.changed_vehicles) <= set(joined.scope_vehicles)
    assert check(restored(joined, m), joined.schedule) == []


def test_a_repair_still_poor_after_the_bounded_widening_tries_the_whole_team_last(case):
    m, s, team = case
    failure, state = Failure(kind="vehicle_lost", vehicle="r0uav1"), state_at(s, NOW)
    paper = repair(m, s, team, failure, state, CONFIG, PAPER)
    # no parents, no lenders: only the last step can widen
    bare = RepairPolicy(widen_levels=0, borrow=0, borrow_teams=False, widen_time_limit=60.0)
    # a threshold below any loss and always adopted: how the whole team is tried is what is under test
    whole = repair(m, s, team, failure, state, CONFIG, replace(bare, whole_team_if_worse=-1.0, adopt_if_better=-1.0))
    assert len(whole.widened) == 1 and whole.widened[0][0] == team.root and whole.widened[0][4], whole.widened
    assert whole.node == team.root and whole.level == 0
    assert set(whole.scope_vehicles) == set(m.vehicles) - {"r0uav1"}
    assert whole.schedule.objective <= paper.schedule.objective + 1e-6
    assert set(whole.changed_vehicles) <= set(whole.scope_vehicles)
    assert check(restored(whole, m), whole.schedule) == []
    # a repair that loses less than the threshold, or the rule switched off: the whole team is not tried
    assert paper.schedule.objective - s.objective < 10.0 * max(1.0, abs(s.objective))
    for off in (replace(bare, whole_team_if_worse=10.0), replace(bare, whole_team_if_worse=None)):
        kept = repair(m, s, team, failure, state, CONFIG, off)
        assert kept.widened == () and kept.node == paper.node
        assert kept.schedule.tasks == paper.schedule.tasks
