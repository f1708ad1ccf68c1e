"""Lazy travel pairs (big missions): only plans that break no travel pair come out, and they are as good."""

from __future__ import annotations

import textwrap

import pytest

from missions import parse_mission
from missions.benchmarks import generated
from missions.planner import PlannerConfig, plan
from tests.plan_checker import check
from tests.unit.test_planner_constraints import HEAD  # the same small map

EAGER = PlannerConfig(time_limit=20, workers=1, seed=0)
LAZY = PlannerConfig(time_limit=20, workers=1, seed=0, lazy_pairs=0)  # every mission counts as big


def mission_of(body: str):
    return parse_mission(textwrap.dedent(HEAD) + textwrap.dedent(body))


def test_lazy_pairs_still_separate_a_vehicles_tasks_by_travel():
    m = mission_of("""
    vehicles:
      a: {kind: copter, sysid: 1, start: base, speed: 10, services: {x: 1}}
      r: {kind: rover, sysid: 2, start: base, speed: 10, services: {y: 1}}
    tasks:
      t1: {at: p, recipes: [{name: r, needs: {x: 1, y: 1}, duration: 5}]}
      t2: {at: q, recipes: [{name: r, needs: {x: 1, y: 1}, duration: 5}]}
      t3: {at: far, recipes: [{name: r, needs: {x: 1}, duration: 5}]}
    """)
    s = plan(m, LAZY)
    assert check(m, s) == []
    assert s.status == "optimal"
    assert s.objective == plan(m, EAGER).objective  # the plain search breaks travel: rounds were needed


def test_lazy_pairs_keep_same_point_and_pointless_tasks_overlapping():
    m = mission_of("""
    vehicles:
      a: {kind: copter, sysid: 1, start: base, speed: 10, services: {cam: 1, radio: 1}}
    tasks:
      pic: {at: p, recipes: [{name: r, needs: {cam: 1}, duration: 30}]}
      relay: {at: p, recipes: [{name: r, needs: {radio: 1}, duration: 30}]}
      call: {recipes: [{name: r, needs: {radio: 1}, duration: 30}]}
      look: {at: q, recipes: [{name: r, needs: {cam: 1}, duration: 30}]}
    """)
    s = plan(m, LAZY)
    assert check(m, s) == []
    assert s.task("pic").start == s.task("relay").start
    assert s.objective == plan(m, EAGER).objective


@pytest.mark.slow
def test_lazy_pairs_on_a_generated_mission_give_checked_plans():
    m = generated.generate(generated.GeneratedSpec(tasks=25, vehicles=6, seed=1))
    lazy, eager = plan(m, LAZY), plan(m, EAGER)
    assert check(m, lazy) == []
    assert lazy.status == eager.status == "optimal"
    assert lazy.objective == eager.objective
