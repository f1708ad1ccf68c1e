"""One small mission per constraint kind, built so the constraint binds; the plan must obey it."""

from __future__ import annotations

import textwrap

import pytest

from missions import PlanningError, parse_mission
from missions.planner import plan
from tests.plan_checker import check
from tests.planning import CFG, checked_plan

HEAD = """
mission: t
origin: {lat: 43.0, lon: 1.0}
weights: {time: 1, reward: 0, cost: 0}
map:
  points: {base: [0, 0], p: [100, 0], q: [100, 100], far: [1000, 0]}
  roads: [[base, p], [p, q], [base, q, 400], [q, far]]
"""


def solve(body: str, head: str = HEAD):
    mission = parse_mission(textwrap.dedent(head) + textwrap.dedent(body))
    return mission, checked_plan(mission)


def test_recipe_chosen_by_what_the_fleet_offers():
    _, s = solve("""
    vehicles:
      a: {kind: copter, sysid: 1, start: base, speed: 10, services: {cam_eo: 1}}
    tasks:
      pic:
        recipes:
          - {name: ir, needs: {cam_eo: 2}, duration: 5}
          - {name: eo, needs: {cam_eo: 1}, duration: 9}
    """)
    assert s.task("pic").recipe == "eo"


def test_units_come_from_two_vehicles_when_one_has_too_few():
    _, s = solve("""
    vehicles:
      a: {kind: copter, sysid: 1, start: base, speed: 10, services: {cam_ir: 1}}
      b: {kind: copter, sysid: 2, start: base, speed: 10, services: {cam_ir: 1}}
    tasks:
      stereo: {recipes: [{name: s, needs: {cam_ir: 2}, duration: 5}]}
    """)
    assert s.task("stereo").agents == {"a": {"cam_ir": 1}, "b": {"cam_ir": 1}}


def test_two_units_from_one_vehicle_that_has_them():
    _, s = solve("""
    vehicles:
      a: {kind: copter, sysid: 1, start: base, speed: 10, services: {cam_ir: 2}}
    tasks:
      stereo: {recipes: [{name: s, needs: {cam_ir: 2}, duration: 5}]}
    """)
    assert s.task("stereo").agents == {"a": {"cam_ir": 2}}


def test_start_window_binds():
    _, s = solve("""
    vehicles:
      a: {kind: copter, sysid: 1, start: base, speed: 10, services: {x: 1}}
    tasks:
      t: {window: {start: [100, 200]}, recipes: [{name: r, needs: {x: 1}, duration: 5}]}
    """)
    assert s.task("t").start == 100


def test_end_window_stretches_duration_within_range():
    _, s = solve("""
    vehicles:
      a: {kind: copter, sysid: 1, start: base, speed: 10, services: {x: 1}}
    tasks:
      t: {window: {start: [0, 0], end: [25, 30]}, recipes: [{name: r, needs: {x: 1}, duration: [10, 30]}]}
    """)
    t = s.task("t")
    assert t.start == 0 and 25 <= t.end <= 30


def test_precedence_binds():
    _, s = solve("""
    vehicles:
      a: {kind: copter, sysid: 1, start: base, speed: 10, services: {x: 1}}
      b: {kind: copter, sysid: 2, start: base, speed: 10, services: {y: 1}}
    tasks:
      first: {recipes: [{name: r, needs: {x: 1}, duration: 20}]}
      second: {after: [first], recipes: [{name: r, needs: {y: 1}, duration: 5}]}
    """)
    assert s.task("second").start >= s.task("first").end == 20


def test_dropped_predecessor_lifts_its_constraint():
    head = HEAD.replace("weights: {time: 1, reward: 0, cost: 0}", "weights: {time: 1, reward: 0, cost: 10}")
    _, s = solve(
        """
    vehicles:
      a: {kind: copter, sysid: 1, start: base, speed: 10, services: {x: 1, y: 1}}
    tasks:
      costly: {optional: true, recipes: [{name: r, needs: {x: 1}, duration: 50, cost: 100}]}
      main: {after: [costly], recipes: [{name: r, needs: {y: 1}, duration: 5}]}
    """,
        head,
    )
    assert s.dropped == ("costly",)
    assert s.task("main").start == 0


def test_max_latency_pulls_the_predecessor_late():
    _, s = solve("""
    vehicles:
      a: {kind: copter, sysid: 1, start: base, speed: 10, services: {x: 1}}
      b: {kind: copter, sysid: 2, start: base, speed: 10, services: {y: 1}}
    tasks:
      a1: {max_latency: 10, recipes: [{name: r, needs: {x: 1}, duration: 5}]}
      b1: {after: [a1], window: {start: [100, 200]}, recipes: [{name: r, needs: {y: 1}, duration: 5}]}
    """)
    assert s.task("b1").start - s.task("a1").end <= 10
    assert s.task("a1").end >= 90


def test_units_in_use_at_once_never_above_what_a_vehicle_has():
    _, s = solve("""
    vehicles:
      a: {kind: copter, sysid: 1, start: base, speed: 10, services: {cam: 1}}
    tasks:
      t1: {recipes: [{name: r, needs: {cam: 1}, duration: 10}]}
      t2: {recipes: [{name: r, needs: {cam: 1}, duration: 10}]}
    """)
    assert s.makespan == 20


def test_colour_mutual_exclusion_serialises_two_services():
    body = """
    vehicles:
      a:
        kind: copter
        sysid: 1
        start: base
        speed: 10
        services: {cam_ir: 1, cam_eo: 1}
        {colours}
    tasks:
      ir: {recipes: [{name: r, needs: {cam_ir: 1}, duration: 10}]}
      eo: {recipes: [{name: r, needs: {cam_eo: 1}, duration: 10}]}
    """
    _, free = solve(body.replace("{colours}", ""))
    assert free.makespan == 10
    _, excl = solve(body.replace("{colours}", "colours: {camera: {capacity: 1, uses: [cam_ir, cam_eo]}}"))
    assert excl.makespan == 20


def test_colour_over_all_services_limits_concurrency():
    _, s = solve("""
    vehicles:
      a:
        kind: copter
        sysid: 1
        start: base
        speed: 10
        services: {x: 1, y: 1, z: 1}
        colours: {power: {capacity: 2, uses: all}}
    tasks:
      tx: {recipes: [{name: r, needs: {x: 1}, duration: 10}]}
      ty: {recipes: [{name: r, needs: {y: 1}, duration: 10}]}
      tz: {recipes: [{name: r, needs: {z: 1}, duration: 10}]}
    """)
    assert s.makespan == 20


def test_consumables_are_never_overdrawn():
    _, s = solve("""
    vehicles:
      a: {kind: copter, sysid: 1, start: base, speed: 10, services: {x: 1}, consumables: {battery: 50}}
      b: {kind: copter, sysid: 2, start: base, speed: 10, services: {x: 1}, consumables: {battery: 50}}
    tasks:
      t1: {recipes: [{name: r, needs: {x: 1}, duration: 10, consumes: {battery: 30}}]}
      t2: {recipes: [{name: r, needs: {x: 1}, duration: 10, consumes: {battery: 30}}]}
    """)
    assert {tuple(s.task("t1").agents), tuple(s.task("t2").agents)} == {("a",), ("b",)}


def test_consumption_is_paid_by_every_vehicle_taking_part():
    _, s = solve("""
    vehicles:
      a: {kind: copter, sysid: 1, start: base, speed: 10, services: {x: 1}, consumables: {battery: 40}}
      b: {kind: copter, sysid: 2, start: base, speed: 10, services: {x: 1}, consumables: {battery: 40}}
      c: {kind: copter, sysid: 3, start: base, speed: 10, services: {x: 1}}
    tasks:
      pair1: {recipes: [{name: r, needs: {x: 2}, duration: 10, consumes: {battery: 30}}]}
      pair2: {recipes: [{name: r, needs: {x: 2}, duration: 10, consumes: {battery: 30}}]}
    """)
    # a and b can each pay once: each pair needs c, so both pairs cannot run at once
    for name in ("pair1", "pair2"):
        assert "c" in s.task(name).agents
    assert s.makespan == 20


def test_copter_flies_straight_before_a_located_task():
    _, s = solve("""
    vehicles:
      a: {kind: copter, sysid: 1, start: base, speed: 10, services: {x: 1}}
    tasks:
      t: {at: far, recipes: [{name: r, needs: {x: 1}, duration: 5}]}
    """)
    assert s.task("t").start == 100
    assert s.travel[0].path == ("base", "far")


def test_rover_drives_around_a_blocked_road():
    head = HEAD.replace(
        "roads: [[base, p], [p, q], [base, q, 400], [q, far]]",
        "roads: [[base, p], [p, q], [base, q, 400], [q, far]]\n  blocked: [[p, q]]",
    )
    _, s = solve(
        """
    vehicles:
      r: {kind: rover, sysid: 1, start: base, speed: 10, services: {drive: 1}}
    tasks:
      t: {at: q, recipes: [{name: r, needs: {drive: 1}, duration: 5}]}
    """,
        head,
    )
    assert s.travel[0].path == ("base", "q")
    assert s.task("t").start == 40


def test_rover_takes_the_shortest_open_road():
    _, s = solve("""
    vehicles:
      r: {kind: rover, sysid: 1, start: base, speed: 10, services: {drive: 1}}
    tasks:
      t: {at: q, recipes: [{name: r, needs: {drive: 1}, duration: 5}]}
    """)
    assert s.travel[0].path == ("base", "p", "q")
    assert s.task("t").start == 20


def test_a_point_no_road_reaches_goes_to_a_copter():
    head = HEAD.replace("[q, far]]", "[q, far]]\n  blocked: [[q, far]]")
    _, s = solve(
        """
    vehicles:
      r: {kind: rover, sysid: 1, start: base, speed: 50, services: {look: 1}}
      c: {kind: copter, sysid: 2, start: base, speed: 5, services: {look: 1}}
    tasks:
      t: {at: far, recipes: [{name: r, needs: {look: 1}, duration: 5}]}
    """,
        head,
    )
    assert s.task("t").agents == {"c": {"look": 1}}


def test_travel_between_points_separates_a_vehicles_tasks():
    _, s = solve("""
    vehicles:
      a: {kind: copter, sysid: 1, start: base, speed: 10, services: {x: 1}}
    tasks:
      t1: {at: p, recipes: [{name: r, needs: {x: 1}, duration: 5}]}
      t2: {at: q, recipes: [{name: r, needs: {x: 1}, duration: 5}]}
    """)
    first, second = sorted(s.tasks, key=lambda t: t.start)
    assert second.start >= first.end + 10


def test_two_services_at_once_at_one_point():
    _, s = solve("""
    vehicles:
      a: {kind: copter, sysid: 1, start: base, speed: 10, services: {cam: 1, radio: 1}}
    tasks:
      pic: {at: p, recipes: [{name: r, needs: {cam: 1}, duration: 30}]}
      relay: {at: p, recipes: [{name: r, needs: {radio: 1}, duration: 30}]}
    """)
    assert s.task("pic").start == s.task("relay").start == 10


def test_any_goal_needs_one_child_and_all_goal_every_child():
    head = HEAD.replace("weights: {time: 1, reward: 0, cost: 0}", "weights: {time: 0, reward: 0, cost: 1}")
    body = """
    vehicles:
      a: {kind: copter, sysid: 1, start: base, speed: 10, services: {x: 1}}
    goals:
      g: {OP: [o1, o2]}
    tasks:
      o1: {optional: true, recipes: [{name: r, needs: {x: 1}, duration: 5, cost: 3}]}
      o2: {optional: true, recipes: [{name: r, needs: {x: 1}, duration: 5, cost: 1}]}
    """
    _, s = solve(body.replace("OP", "any"), head)
    assert [t.task for t in s.tasks] == ["o2"]
    _, s = solve(body.replace("OP", "all"), head)
    assert sorted(t.task for t in s.tasks) == ["o1", "o2"]


def test_objective_is_the_design_formula():
    head = HEAD.replace("weights: {time: 1, reward: 0, cost: 0}", "weights: {time: 2, reward: 10, cost: 0.5}")
    _, s = solve(
        """
    vehicles:
      a: {kind: copter, sysid: 1, start: base, speed: 10, services: {x: 1}}
    tasks:
      t: {recipes: [{name: r, needs: {x: 1}, duration: 7, reward: 3, cost: 4}]}
      o: {optional: true, recipes: [{name: r, needs: {x: 1}, duration: 5, reward: 0.1, cost: 1}]}
    """,
        head,
    )
    assert s.dropped == ("o",)
    assert s.objective == pytest.approx(2 * 7 + 0.5 * 4 - 10 * 3)


def test_optional_task_kept_when_its_reward_pays():
    head = HEAD.replace("weights: {time: 1, reward: 0, cost: 0}", "weights: {time: 1, reward: 10, cost: 1}")
    _, s = solve(
        """
    vehicles:
      a: {kind: copter, sysid: 1, start: base, speed: 10, services: {x: 1, y: 1}}
    tasks:
      t: {recipes: [{name: r, needs: {x: 1}, duration: 7}]}
      o: {optional: true, recipes: [{name: r, needs: {y: 1}, duration: 5, reward: 2, cost: 1}]}
    """,
        head,
    )
    assert s.dropped == ()


def test_infeasible_mission_names_the_conflict():
    mission = parse_mission(
        textwrap.dedent(HEAD)
        + textwrap.dedent("""
    vehicles:
      a: {kind: copter, sysid: 1, start: base, speed: 10, services: {x: 1}}
    tasks:
      t: {at: far, window: {start: [0, 50]}, recipes: [{name: r, needs: {x: 1}, duration: 5}]}
    """)
    )
    with pytest.raises(PlanningError) as e:
        plan(mission, CFG)
    assert e.value.status == "infeasible"
    assert any("window.start" in c and "'t'" in c for c in e.value.conflicts)


def test_unstaffable_task_is_named_without_solving():
    mission = parse_mission(
        textwrap.dedent(HEAD)
        + textwrap.dedent("""
    vehicles:
      a: {kind: copter, sysid: 1, start: base, speed: 10, services: {x: 1}}
    tasks:
      t: {recipes: [{name: r, needs: {x: 3}, duration: 5}]}
    """)
    )
    with pytest.raises(PlanningError) as e:
        plan(mission, CFG)
    assert "x 3 needed, 1 can get there" in str(e.value)


def test_paper_example_plans_and_checks(paper_mission):
    s = plan(paper_mission, CFG)
    assert s.status == "optimal"
    assert check(paper_mission, s) == []
    # the rovers go round by the bridge: the ford-ridge road is blocked
    rover_legs = [leg for leg in s.travel if leg.agent in ("c", "d") and leg.to == "ridge"]
    assert rover_legs and all("bridge" in leg.path for leg in rover_legs)


def test_figure_2_agent_respects_its_colours():
    from missions import load_mission
    from tests.conftest import EXAMPLES

    mission = load_mission(EXAMPLES / "colours.yaml")
    s = plan(mission, CFG)
    assert check(mission, s) == []
    x1 = [t for t in s.tasks if "x1" in t.agents]
    eta = [t for t in x1 if "eta" in t.agents["x1"]]
    assert eta, "the relay-video recipe puts eta on x1"
    # eta (emit video) runs alone on x1: no other x1 task overlaps it
    for e in eta:
        for t in x1:
            if t is not e:
                assert t.end <= e.start or t.start >= e.end, (e, t)


@pytest.mark.parametrize(
    ("roads", "said"),
    [
        ("[[base, p], [p, q]]", "no road reaches far for rover r"),
        ("[[base, p], [p, q], [q, far]]\n  blocked: [[q, far]]", "every road to far is blocked for rover r"),
        ("[[p, q], [q, far]]", "no road leaves base, where rover r starts"),
    ],
)
def test_a_point_no_road_reaches_is_named_with_the_rover(roads, said):
    # issue 23, finding 7: the report said only "x 1 needed, 0 can get there", nothing of roads
    head = textwrap.dedent(HEAD).replace("  roads: [[base, p], [p, q], [base, q, 400], [q, far]]", f"  roads: {roads}")
    mission = parse_mission(
        head
        + textwrap.dedent("""
    vehicles:
      r: {kind: rover, sysid: 1, start: base, speed: 4, services: {x: 1}}
    tasks:
      t: {at: far, recipes: [{name: r, needs: {x: 1}, duration: 5}]}
    """)
    )
    with pytest.raises(PlanningError) as e:
        plan(mission, CFG)
    assert "x 1 needed, 0 can get there" in str(e.value) and said in str(e.value)
