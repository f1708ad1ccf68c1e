"""Predicted events: the plan net carries the alternative course from a choice place, and it reduces."""

from __future__ import annotations

import pytest

from missions.errors import NetError
from missions.loader import parse_mission
from missions.net.analysis import check_invariants
from missions.net.build import build_net
from missions.net.hierarchy import team_plan
from missions.net.petri import replay, route
from missions.net.reduce import reduce_net
from missions.schedule import Schedule, ScheduledTask

MISSION = """
mission: choice
origin: {lat: 43.5, lon: 1.4, alt: 0}
map:
  points: {base: [0, 0], spot: [100, 0]}
vehicles:
  x: {kind: copter, sysid: 1, link: "udpin://127.0.0.1:14550", start: base, speed: 10, services: {cam: 1, fly: 1}}
  y: {kind: copter, sysid: 2, link: "udpin://127.0.0.1:14550", start: base, speed: 10, services: {cam: 1, fly: 1}}
tasks:
  look:   {recipes: [{name: snap, needs: {cam: 1}, duration: [10, 10]}]}
  relook: {optional: true, recipes: [{name: snap2, needs: {cam: 1}, duration: [10, 10]}]}
  go:     {after: [look], recipes: [{name: fly, needs: {fly: 1}, duration: [10, 10]}]}
  guard:  {recipes: [{name: watch, needs: {cam: 1}, duration: [45, 45]}]}
events:
  - {name: blurred, kind: predicted, task: look, alternative: [relook]}
  - {name: lost, kind: identified, affects: {service: cam}}
"""


def _t(name: str, start: float, end: float, *agents: str) -> ScheduledTask:
    return ScheduledTask(task=name, recipe=name, start=start, end=end, agents={a: {"cam": 1} for a in agents})


def _s(*tasks: ScheduledTask) -> Schedule:
    return Schedule(
        mission="choice",
        status="feasible",
        objective=0,
        solve_seconds=0,
        tasks=tasks,
        makespan=max(t.end for t in tasks),
    )


@pytest.fixture(scope="module")
def mission():
    return parse_mission(MISSION)


MAIN = _s(_t("look", 10, 20, "x"), _t("go", 30, 40, "x"), _t("guard", 5, 50, "y"))
ALT = _s(_t("look", 10, 20, "x"), _t("relook", 25, 35, "x"), _t("go", 45, 55, "x"), _t("guard", 5, 50, "y"))


def test_the_alternative_leaves_the_uncertain_task_as_a_second_branch(mission):
    net = build_net(MAIN, mission, branches={"blurred": ALT})
    assert net.choices == {"blurred": ("p:look",)}
    outs = sorted(net.graph.successors("p:look"))
    assert len(outs) == 2
    assert sorted(net.transition(t).branch or "" for t in outs) == ["", "blurred"]
    assert net.place("p:relook@blurred").branch == "blurred"
    assert "p:guard@blurred" not in net.graph  # y's course is the same either way
    assert check_invariants(net) == ()


def test_replay_and_routes_follow_the_chosen_branch(mission):
    net = build_net(MAIN, mission, branches={"blurred": ALT})
    main_places = {p for s in replay(net) for p in s.marking}
    alt_places = {p for s in replay(net, branch="blurred") for p in s.marking}
    assert "p:go" in main_places and "p:relook@blurred" not in main_places
    assert "p:relook@blurred" in alt_places and "p:go" not in alt_places
    assert "p:relook@blurred" in route(net, "x", branch="blurred")
    assert "p:relook@blurred" not in route(net, "x")
    with pytest.raises(NetError):
        replay(net, branch="nope")


def test_choice_rule_abbreviates_both_courses(mission):
    net = build_net(MAIN, mission, branches={"blurred": ALT})
    red = reduce_net(net)
    assert "alt" in [s.rule for s in red.steps]
    assert not red.blocks
    alt = next(s for s in red.steps if s.rule == "alt")
    assert "alt(" in red.names[red.root]
    plan = team_plan(net)
    assert sorted(plan.leaves()) == sorted(net.places)
    assert plan.node(alt.place).rule == "alt"


def test_a_shared_later_task_pulls_its_other_vehicles_into_the_branch(mission):
    main = _s(_t("look", 10, 20, "x"), _t("go", 30, 40, "x", "y"))
    alt = _s(_t("look", 10, 20, "x"), _t("relook", 25, 35, "x"), _t("go", 45, 55, "x", "y"))
    net = build_net(main, mission, branches={"blurred": alt})
    # y waits at its start either way, but joins a different `go`: its start place is a choice too
    assert net.choices["blurred"] == ("p:look", "p:start:y")
    assert "p:go@blurred" in net.graph
    assert check_invariants(net) == ()
    plan = team_plan(net)
    # each course is reduced on its own, then the choice rule takes both
    assert not plan.reduction.blocks
    alt = next(n for n in plan.walk() if plan.node(n).rule == "alt")
    courses = plan.children(alt)
    assert len(courses) == 2
    assert {"p:go", "p:go@blurred"} <= set(plan.leaves())
    assert "p:go" in set(plan.walk(courses[0])) | set(plan.walk(courses[1]))
    assert sorted(plan.leaves()) == sorted(net.places)


def test_bad_branches_are_refused(mission):
    with pytest.raises(NetError, match="not a predicted event"):
        build_net(MAIN, mission, branches={"lost": ALT})
    with pytest.raises(NetError, match="need the mission"):
        build_net(MAIN, None, branches={"blurred": ALT})
    rewritten = _s(_t("look", 10, 20, "x"), _t("go", 30, 40, "x"), _t("guard", 8, 50, "y"))
    with pytest.raises(NetError, match="executed prefix"):
        build_net(MAIN, mission, branches={"blurred": rewritten})
