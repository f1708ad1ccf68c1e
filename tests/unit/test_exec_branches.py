"""Predicted-event branches start from where the vehicles really are at the choice point, travel
included; a branch that cannot fit from there is reported at planning time, not assumed."""

from __future__ import annotations

import math

from missions import parse_mission
from missions.branches import branch_plans
from missions.planner import PlannerConfig, plan

CFG = PlannerConfig(time_limit=10, workers=1, seed=0)

# u looks at east (arrives 30 s, done at 40 s: the choice point); v flies west from 0 s for `far`,
# so at 40 s it is 400 m west of base, 700 m from east.
BRANCH = """\
mission: branch-travel
origin: {lat: 43.5, lon: 1.4, alt: 0}
map:
  points: {base: [0, 0], east: [300, 0], west: [-600, 0]}
vehicles:
  u: {kind: copter, sysid: 1, link: "udpin://127.0.0.1:14550", start: base, speed: 10, services: {cam: 1, fly: 1}}
  v: {kind: copter, sysid: 2, link: "udpin://127.0.0.1:14550", start: base, speed: 10, services: {cam: 1, zoom: 1}}
tasks:
  look:   {at: east, recipes: [{name: snap, needs: {cam: 1}, duration: [10, 10]}]}
  far:    {at: west, recipes: [{name: survey, needs: {zoom: 1}, duration: [10, 10]}]}
  relook: {at: east, optional: true, window: {end: [0, DEADLINE]},
           recipes: [{name: zoom, needs: {zoom: 1}, duration: [10, 10]}]}
events:
  - {name: blurred, kind: predicted, task: look, alternative: [relook]}
"""


def _mission(deadline: float):
    return parse_mission(BRANCH.replace("DEADLINE", f"{deadline:g}"))


def test_the_branch_starts_v_where_it_is_at_the_choice_point():
    m = _mission(200)
    main = plan(m, CFG)
    assert main.task("look").end == 40.0 and main.task("far").start == 60.0
    branches, missing = branch_plans(m, main, CFG)
    assert missing == {}
    alt, alt_mission = branches["blurred"]
    # where v really is at 40 s: 400 m west of base, on its way there since 0 s
    tau, pos = 40.0, (-400.0, 0.0)
    for name in ("relook", "far"):
        t = alt.task(name)
        x, y = m.map.points[t.at]
        assert t.start >= tau + math.hypot(x - pos[0], y - pos[1]) / 10 - 1e-6, name
    # it goes on west (20 s), then east (90 s): the old branch had it at east by 40 s
    assert (alt.task("far").start, alt.task("relook").start) == (60.0, 160.0)
    assert alt.task("look") == main.task("look")  # the plan so far is kept
    # its travel: the leg flown by 40 s, cut where v is, then on from there
    legs = [(leg.origin, leg.to, leg.start, leg.end) for leg in alt.travel if leg.agent == "v"]
    here = next(p for p in alt_mission.map.points if p.startswith("@v"))
    assert alt_mission.map.points[here] == pos
    assert legs == [("base", here, 0.0, 40.0), (here, "west", 40.0, 60.0), ("west", "east", 70.0, 160.0)]
    assert [g.goal for g in alt.goals if g.met] == ["blurred (branch)"]


def test_a_branch_that_cannot_fit_from_there_is_reported():
    # relook by 100 s: v cannot be at east before 110 s; the old branch put it there at 40 s
    m = _mission(100)
    main = plan(m, CFG)
    branches, missing = branch_plans(m, main, CFG)
    assert branches == {}
    why = missing["blurred"]
    assert "40 s" in why and "v between base and west" in why
    assert "infeasible" in why and "relook" in why


def test_a_vehicle_busy_at_the_choice_point_keeps_its_task_and_its_place():
    # v already at east doing `far` there when look ends: relook follows at once, no travel
    text = _mission(200)
    m = parse_mission(
        BRANCH.replace("DEADLINE", "200")
        .replace("far:    {at: west", "far:    {at: east")
        .replace("duration: [10, 10]}]}\n  relook", "duration: [30, 30]}]}\n  relook")
    )
    assert text.tasks["far"].at == "west"
    main = plan(m, CFG)
    far = main.task("far")
    assert far.start < 40.0 < far.end
    ((alt, _),) = branch_plans(m, main, CFG)[0].values()
    assert alt.task("far") == far
    assert alt.task("relook").start == far.end
    assert not [leg for leg in alt.travel if leg.agent == "v" and leg.start >= 40.0]
