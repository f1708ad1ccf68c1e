"""The team plan of big generated missions keeps structure: deep, small subteams, no catch-all transfer."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from missions.benchmarks.generated import GeneratedSpec, generate
from missions.net.analysis import invariant_check
from missions.net.build import build_net
from missions.net.hierarchy import team_plan
from missions.net.samples import pattern_nets
from missions.net.shape import plan_shape
from missions.schedule import Schedule

DATA = Path(__file__).parent / "data"


def _plan(tasks: int, seed: int) -> tuple:
    # the planner's plans (4-5 s, 1 worker), saved: the test reduces, it does not solve
    mission = generate(GeneratedSpec(tasks=tasks, vehicles=8, seed=seed))
    schedule = Schedule.from_dict(json.loads((DATA / f"{mission.name}.plan.json").read_text()))
    return schedule, team_plan(build_net(schedule, mission))


@pytest.mark.parametrize(("tasks", "seed"), [(50, 2), (40, 1)])
def test_generated_missions_reduce_into_a_deep_hierarchy_of_small_subteams(tasks, seed):
    schedule, plan = _plan(tasks, seed)
    shape = plan_shape(plan)
    assert shape.tasks == len(schedule.tasks) and shape.fleet == 8  # optional tasks the plan dropped aside
    assert shape.depth >= 3
    assert shape.most_direct_tasks <= tasks / 2
    assert shape.small_share >= 0.8
    assert shape.team_children <= 8  # the old root transfer of the 40-task plan: 15 children, all 8 vehicles
    # the transfer region at the root of the 40-task plan had 15 children over the whole team and
    # mission; split into the parts that interact, no node holds more than a handful of places
    transfers = [n for n in plan.tree.nodes if plan.node(n).rule == "xfer"]
    assert all(plan.tree.out_degree(n) <= 8 for n in transfers)
    if (tasks, seed) == (40, 1):
        assert len(transfers) > 1 and plan.node(plan.root).rule == "xfer"
        assert plan.tree.out_degree(plan.root) <= 6
    assert not plan.reduction.blocks
    # every scheduled task is still a leaf, once
    assert sorted(plan.tasks_under(plan.root)) == sorted(t.task for t in schedule.tasks)


def test_invariant_check_says_when_it_stops_at_the_state_limit():
    net = pattern_nets()["xfer"]
    full = invariant_check(net)
    assert full.complete and full.problems == () and full.markings > 3
    cut = invariant_check(net, explore_limit=2)
    assert not cut.complete and "STOPPED" in cut.text()
