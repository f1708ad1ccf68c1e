"""Goals and recipes as docs/design.md ("Semantics") words them: a task is required only where the goal tree
requires it, and a recipe the fleet cannot serve is unusable (a warning), not a reason to refuse the file."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import pytest

from missions import PlanningError, parse_mission
from missions.planner import PlannerConfig, plan
from tests.planning import checked_plan

HEAD = """\
mission: g
origin: {lat: 43.0, lon: 1.0}
weights: {time: 1, reward: 1, cost: 0}
map:
  points: {base: [0, 0], ridge: [100, 0]}
vehicles:
  a: {kind: copter, sysid: 1, start: base, speed: 10, services: {cam: 1, fly: 1}}
"""

ANY = (
    HEAD
    + """\
goals:
  pick: {any: [quick, slow]}
tasks:
  quick: {recipes: [{name: r, needs: {cam: 1}, duration: [15, 15]}]}
  slow:  {recipes: [{name: r, needs: {cam: 1}, duration: [800, 800]}]}
  report: {after: [quick, slow], recipes: [{name: r, needs: {fly: 1}, duration: [5, 5]}]}
"""
)


def solve(text: str):
    m = parse_mission(text, source="m.yaml")
    return m, checked_plan(m)


def test_any_schedules_only_the_task_the_objective_prefers():
    # both were forced (makespan 820 s where 20 s would do): neither is optional, but `any` needs one
    m, s = solve(ANY)
    assert {t.task for t in s.tasks} == {"quick", "report"}
    assert s.dropped == ("slow",)
    assert s.makespan == 20.0  # report after quick only: slow's `after` is lifted with it
    assert m.required_tasks() == {"report"}
    (pick,) = s.goals
    assert (pick.goal, pick.op, pick.met, pick.tasks) == ("pick", "any", True, ("quick",))


def test_a_reward_can_make_the_planner_do_both():
    # both: 30 s − 70 reward; slow alone: 15 − 50; quick alone: 20 − 20
    _, s = solve(
        ANY.replace("duration: [800, 800]}", "duration: [10, 10], reward: 50}").replace(
            "duration: [15, 15]}", "duration: [15, 15], reward: 20}"
        )
    )
    assert {t.task for t in s.tasks} == {"quick", "slow", "report"}


def test_all_under_a_root_requires_and_any_below_it_chooses():
    m, s = solve(
        HEAD
        + """\
    goals:
      mission: {all: [survey, extras]}
      survey: {all: [look]}
      extras: {any: [snap, film]}
    tasks:
      look: {at: ridge, recipes: [{name: r, needs: {cam: 1}, duration: [10, 10]}]}
      snap: {at: ridge, recipes: [{name: r, needs: {cam: 1}, duration: [5, 5]}]}
      film: {at: ridge, recipes: [{name: r, needs: {cam: 1}, duration: [50, 50]}]}
      spare: {optional: true, recipes: [{name: r, needs: {fly: 1}, duration: [5, 5]}]}
      loose: {recipes: [{name: r, needs: {fly: 1}, duration: [5, 5]}]}
    """.replace("    ", "")
    )
    assert m.required_tasks() == {"look", "loose"}  # loose: under no goal, not optional
    assert {t.task for t in s.tasks} == {"look", "snap", "loose"}
    met = {g.goal: (g.met, g.tasks) for g in s.goals}
    assert met == {"mission": (True, ("look", "snap")), "survey": (True, ("look",)), "extras": (True, ("snap",))}


def test_a_goal_with_an_unmet_child_is_reported_unmet():
    # a non-root goal may fail as long as the root holds
    _, s = solve(
        HEAD
        + """\
    goals:
      root: {any: [both, quick]}
      both: {all: [quick, slow]}
    tasks:
      quick: {recipes: [{name: r, needs: {cam: 1}, duration: [15, 15]}]}
      slow:  {recipes: [{name: r, needs: {cam: 1}, duration: [800, 800]}]}
    """.replace("    ", "")
    )
    met = {g.goal: (g.met, g.tasks) for g in s.goals}
    assert met == {"root": (True, ("quick",)), "both": (False, ("quick",))}


def test_the_plan_json_says_which_goals_are_met_and_by_which_tasks(tmp_path):
    f = tmp_path / "m.yaml"
    f.write_text(ANY, encoding="utf-8")
    out = subprocess.run(
        [sys.executable, "-m", "gcs.cli", "plan", str(f), "--json", "--workers", "1", "--quiet"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    assert d["goals"] == [{"goal": "pick", "op": "any", "met": True, "tasks": ["quick"]}]
    assert {"mission", "status", "objective", "makespan", "solve_seconds", "tasks", "dropped", "travel"} <= set(d)


LIDAR = (
    HEAD
    + """\
tasks:
  scan:
    at: ridge
    recipes:
      - {name: lidar-scan, needs: {lidar: 1}, duration: [10, 10]}
      - {name: photo, needs: {cam: 1}, duration: [30, 30]}
"""
)


def test_a_recipe_nobody_serves_leaves_the_others():
    # refused with exit 2 ("no vehicle offers service 'lidar'") though the camera recipe is feasible
    m, s = solve(LIDAR)
    assert s.task("scan").recipe == "photo"
    (w,) = m.warnings
    assert w.render("m.yaml").startswith(
        "m.yaml:12: tasks.scan.recipes[0].needs.lidar: no vehicle offers service 'lidar'"
    )


def test_a_required_task_no_recipe_of_which_can_be_served_is_infeasible_naming_it():
    m = parse_mission(LIDAR.replace("{cam: 1}, duration: [30, 30]", "{cam: 2}, duration: [30, 30]"))
    with pytest.raises(PlanningError) as e:
        plan(m, PlannerConfig(time_limit=10, workers=1, seed=0, explain=False))  # found without solving
    assert e.value.status == "infeasible"
    (why,) = e.value.conflicts
    assert why == (
        "task 'scan' is required and no recipe of it can be served: recipe 'lidar-scan' needs lidar "
        "(no vehicle offers it) | recipe 'photo' needs cam 2 needed, 1 can get there"
    )


def test_an_optional_task_no_vehicle_can_serve_is_dropped():
    _, s = solve(
        LIDAR.replace("  scan:\n", "  scan:\n    optional: true\n").replace(
            "      - {name: photo, needs: {cam: 1}, duration: [30, 30]}\n", ""
        )
    )
    assert s.tasks == () and s.dropped == ("scan",)


def test_the_cli_warns_on_stderr_and_exits_3_naming_the_task(tmp_path):
    ok = tmp_path / "ok.yaml"
    ok.write_text(LIDAR, encoding="utf-8")
    out = subprocess.run(
        [sys.executable, "-m", "gcs.cli", "plan", str(ok), "--workers", "1", "--quiet"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    assert f"{ok}:12: tasks.scan.recipes[0].needs.lidar: no vehicle offers service 'lidar'" in out.stderr
    assert "photo" in out.stdout
    bad = tmp_path / "bad.yaml"
    bad.write_text(LIDAR.replace("      - {name: photo, needs: {cam: 1}, duration: [30, 30]}\n", ""), encoding="utf-8")
    out = subprocess.run(
        [sys.executable, "-m", "gcs.cli", "plan", str(bad), "--workers", "1", "--quiet"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 3
    assert (
        "task 'scan' is required and no recipe of it can be served: recipe 'lidar-scan' needs lidar "
        "(no vehicle offers it)" in out.stderr
    )


def test_old_plan_files_without_goals_still_load():
    from missions.schedule import Schedule

    _, s = solve(ANY)
    d = s.to_dict()
    del d["goals"]
    old = Schedule.from_dict(json.loads(json.dumps(d)))
    assert old.goals == () and old.tasks == s.tasks
    assert Schedule.from_dict(s.to_dict()).goals == s.goals


@pytest.mark.parametrize(
    "body",
    [
        textwrap.dedent("""\
    goals:
      g: {all: [look]}
    tasks:
      look: {optional: true, recipes: [{name: r, needs: {cam: 1}, duration: [5, 5]}]}
    """)
    ],
)
def test_an_optional_task_a_root_all_goal_needs_is_still_done(body):
    m, s = solve(HEAD + body)
    assert m.required_tasks() == frozenset() and {t.task for t in s.tasks} == {"look"}


def test_gcs_plan_table_says_which_goals_are_met_and_what_was_left(tmp_path, capsys):
    from gcs.cli import main

    f = tmp_path / "any.yaml"
    f.write_text(ANY, encoding="utf-8")
    assert main(["plan", str(f), "--workers", "1", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "goals:\n  pick (any): met by quick\n" in out
    assert "dropped (not required, reward lost): slow" in out
    assert "not reproducible" not in out  # one worker, proven optimal
