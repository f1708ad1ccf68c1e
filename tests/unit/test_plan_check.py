"""A saved plan is re-checked against the mission file it is flown with (missions.plan_check, pure)."""

from __future__ import annotations

from dataclasses import replace

import pytest
from hypothesis import HealthCheck, given, settings

from missions import PlanningError, load_mission, parse_mission
from missions.plan_check import PlanMismatchError, check_plan, ensure_fits
from missions.planner import PlannerConfig, plan
from missions.schedule import Schedule
from tests.conftest import EXAMPLES
from tests.unit.test_planner_properties import missions

CFG = PlannerConfig(workers=1, seed=0, time_limit=10)
PAPER = EXAMPLES / "paper.yaml"


@pytest.fixture(scope="module")
def paper_schedule(paper_mission) -> Schedule:
    return plan(paper_mission, CFG)


def edited(tmp_path, old: str, new: str, count: int = 1):
    """The paper mission with one edit, as an operator would make it after planning."""
    text = PAPER.read_text()
    assert old in text, old
    path = tmp_path / "edited.yaml"
    path.write_text(text.replace(old, new, count))
    return load_mission(path)


def messages(mission, schedule) -> list[str]:
    return [f"{p.path}: {p.message}" for p in check_plan(mission, schedule)]


@pytest.mark.parametrize("name", sorted(p.name for p in EXAMPLES.glob("*.yaml")))
def test_every_bundled_example_s_plan_fits_its_file(name):
    mission = load_mission(EXAMPLES / name)
    assert check_plan(mission, plan(mission, CFG)) == ()


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True)
@given(missions())
def test_every_plan_the_planner_returns_fits_its_mission(mission):
    try:
        s = plan(mission, PlannerConfig(time_limit=5, workers=1, seed=0, explain=False))
    except PlanningError:
        return
    assert check_plan(mission, s) == ()


def test_a_plan_read_back_from_its_json_still_fits(paper_mission, paper_schedule):
    again = Schedule.from_dict(paper_schedule.to_dict())
    assert check_plan(paper_mission, again) == ()


def test_another_mission(paper_mission, paper_schedule):
    other = replace(paper_mission, name="elsewhere")
    assert (
        messages(other, paper_schedule)[0]
        == "mission: the plan is for mission 'stereo-survey'; the file is mission 'elsewhere'"
    )


def test_a_vehicle_renamed(tmp_path, paper_schedule):
    m = edited(tmp_path, "\n  b:\n", "\n  b2:\n")
    got = messages(m, paper_schedule)
    assert any("no vehicle 'b' in the file (did you mean 'b2'?)" in g for g in got), got


def test_another_fleet_without_the_ir_cameras(paper_mission, paper_schedule):
    vs = paper_mission.vehicles
    no_ir = {
        n: replace(v, services={s: k for s, k in v.services.items() if s != "cam_ir"}, colours=())
        for n, v in vs.items()
    }
    got = messages(replace(paper_mission, vehicles=no_ir), paper_schedule)
    assert any("provides 1 cam_ir; the file gives it 0" in g for g in got), got


def test_a_task_renamed(tmp_path, paper_schedule):
    text = PAPER.read_text().replace("stereo", "stereo_pair")
    path = tmp_path / "renamed.yaml"
    path.write_text(text)
    got = messages(load_mission(path), paper_schedule)
    assert any("no task 'stereo' in the file (did you mean 'stereo_pair'?)" in g for g in got), got
    assert "tasks: stereo_pair is required by the file (its goals) but not in the plan" in got


def test_a_recipe_renamed_or_longer(tmp_path, paper_schedule):
    s = paper_schedule.task("stereo")
    m = edited(tmp_path, f"name: {s.recipe},", f"name: {s.recipe}2,")
    got = messages(m, paper_schedule)
    assert any(f"no recipe {s.recipe!r} in the file (did you mean '{s.recipe}2'?)" in g for g in got), got
    m = edited(tmp_path, "duration: [30, 45]", "duration: [50, 60]")
    got = messages(m, paper_schedule)
    assert any(
        f"stereo ({s.recipe}): lasts {s.end - s.start:g} s; the file's duration is [50, 60]" in g for g in got
    ), got


def test_a_time_bound_the_plan_breaks(tmp_path, paper_schedule):
    start = paper_schedule.task("stereo").start
    m = edited(tmp_path, "window: {start: [0, 900], end: [0, 1200]}", f"window: {{start: [0, {start - 10:g}]}}")
    got = messages(m, paper_schedule)
    assert any(f"starts at {start:g} s, outside the file's window.start [0, {start - 10:g}]" in g for g in got), got


def test_a_slower_vehicle_a_blocked_road_and_a_moved_start(tmp_path, paper_mission, paper_schedule):
    slow = replace(
        paper_mission, vehicles={**paper_mission.vehicles, "c": replace(paper_mission.vehicles["c"], speed=1.0)}
    )
    assert any("c: " in g and "takes" in g and "the plan allows" in g for g in messages(slow, paper_schedule))
    road = next(leg for leg in paper_schedule.travel if leg.agent == "d" and len(leg.path) > 2)
    a, b = road.path[0], road.path[1]
    shut = replace(paper_mission, map=replace(paper_mission.map, blocked=((a, b),)))
    assert any(f"d drives {a}-{b}, blocked in the file" in g for g in messages(shut, paper_schedule))
    moved = replace(
        paper_mission, vehicles={**paper_mission.vehicles, "a": replace(paper_mission.vehicles["a"], start="ridge")}
    )
    assert any(
        g.startswith("travel[") and "from its start ridge its tasks need" in g for g in messages(moved, paper_schedule)
    )


def test_a_fractional_duration_rounded_by_a_planner_is_refused():
    # issue 11: `duration: [20.5, 20.5]` planned as 20 s breaks the file it came from
    m = parse_mission("""
mission: tenths
origin: {lat: 0, lon: 0}
map: {points: {base: [0, 0]}}
vehicles: {x: {kind: copter, sysid: 1, link: "udpin://127.0.0.1:14550", start: base, speed: 5, services: {cam: 1}}}
tasks:
  snap: {window: {start: [10.4, 30]}, recipes: [{name: one, needs: {cam: 1}, duration: [20.5, 20.5]}]}
""")

    def schedule(start, end):
        return Schedule.from_dict(
            {
                "mission": "tenths",
                "status": "optimal",
                "objective": end,
                "makespan": end,
                "tasks": [{"task": "snap", "recipe": "one", "start": start, "end": end, "agents": {"x": {"cam": 1}}}],
            }
        )

    assert check_plan(m, schedule(10.4, 30.9)) == ()
    got = messages(m, schedule(10.0, 30.0))
    assert got == [
        "tasks[0]: snap (one): lasts 20 s; the file's duration is [20.5, 20.5]",
        "tasks[0].start: snap (one): starts at 10 s, outside the file's window.start [10.4, 30]",
    ]


def test_a_plan_file_without_a_plan_and_figures_that_do_not_add_up(paper_mission, paper_schedule):
    none = replace(paper_schedule, status="infeasible", tasks=(), travel=())
    assert messages(paper_mission, none)[0] == "status: infeasible: the file holds no plan to fly"
    off = replace(paper_schedule, objective=paper_schedule.objective + 5)
    assert [g for g in messages(paper_mission, off) if g.startswith("objective:")]


def test_goals_as_design_says_any_is_chosen_all_is_required():
    m = parse_mission("""
mission: goals
origin: {lat: 0, lon: 0}
map: {points: {base: [0, 0]}}
vehicles: {x: {kind: copter, sysid: 1, link: "udpin://127.0.0.1:14550", start: base, speed: 5, services: {cam: 1}}}
goals:
  top: {all: [must, either]}
  either: {any: [quick, slow]}
tasks:
  must:  {recipes: [{name: r, needs: {cam: 1}, duration: [5, 5]}]}
  quick: {recipes: [{name: r, needs: {cam: 1}, duration: [5, 5]}]}
  slow:  {recipes: [{name: r, needs: {cam: 1}, duration: [800, 800]}]}
  loose: {recipes: [{name: r, needs: {cam: 1}, duration: [5, 5]}]}
""")
    assert m.required_tasks() == {"must", "loose"}  # loose is under no goal

    def with_tasks(*names):
        tasks = [
            {"task": n, "recipe": "r", "start": 5.0 * i, "end": 5.0 * (i + 1), "agents": {"x": {"cam": 1}}}
            for i, n in enumerate(names)
        ]
        end = 5.0 * len(names)
        return Schedule.from_dict(
            {
                "mission": "goals",
                "status": "optimal",
                "objective": end,
                "makespan": end,
                "tasks": tasks,
                "dropped": sorted({"quick", "slow"} - set(names)),
            }
        )

    assert check_plan(m, with_tasks("must", "quick", "loose")) == ()
    got = messages(m, with_tasks("must", "loose"))
    assert got == ["tasks: goal top (all of must, either) is not met"]


def test_ensure_fits_raises_with_every_reason_and_how_to_plan_again(tmp_path, paper_schedule):
    m = edited(tmp_path, "\n  b:\n", "\n  b2:\n")
    with pytest.raises(PlanMismatchError) as e:
        ensure_fits(m, paper_schedule, plan_source="p.json")
    text = str(e.value)
    assert text.startswith("p.json: tasks[")
    assert text.splitlines()[-1] == f"(checked against {m.source}; plan it again: gcs plan {m.source} --out p.json)"
    assert e.value.title == "the plan does not fit the mission file"
