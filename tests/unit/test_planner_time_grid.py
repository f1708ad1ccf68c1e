"""Times are kept as written (docs/design.md, "Semantics"): the planner's grid comes from the file, or the file
is refused with the reason; a bound is never rounded the wrong way."""

from __future__ import annotations

import json
import textwrap

import pytest

from missions import MissionFileError, parse_mission
from missions.model import time_grid_ms
from missions.planner import plan
from tests.harness import gcs
from tests.plan_checker import check
from tests.planning import CFG, checked_plan

HEAD = """\
mission: t
origin: {lat: 43.0, lon: 1.0}
weights: {time: 1, reward: 0, cost: 0}
map:
  points: {base: [0, 0], p: [105, 0]}
vehicles:
  a: {kind: copter, sysid: 1, start: base, speed: 10, services: {cam: 1, fly: 1}}
"""


def mission(body: str, head: str = HEAD, source: str = "m.yaml"):
    return parse_mission(head + textwrap.dedent(body), source=source)


def solve(body: str, head: str = HEAD):
    m = mission(body, head)
    return m, checked_plan(m)


def test_a_fractional_duration_is_planned_as_written():
    # the 1 s grid planned [20.5, 20.5] as 20 s
    m, s = solve("""
    tasks:
      look: {recipes: [{name: r, needs: {cam: 1}, duration: [20.5, 20.5]}]}
    """)
    t = s.task("look")
    assert t.end - t.start == 20.5
    assert s.makespan == 20.5 and s.objective == 20.5
    assert time_grid_ms(m) == 500


def test_a_window_start_of_tenths_is_kept_not_rounded_down():
    # the 1 s grid started this at 10, before its window opens
    _, s = solve("""
    tasks:
      look: {window: {start: [10.4, 30]}, recipes: [{name: r, needs: {cam: 1}, duration: [5, 5]}]}
    """)
    assert s.task("look").start == 10.4
    assert s.task("look").end == 15.4


def test_latest_bounds_and_latencies_are_not_rounded_up():
    _, s = solve("""
    tasks:
      first: {max_latency: 0.3, recipes: [{name: r, needs: {cam: 1}, duration: [2, 2]}]}
      late:  {window: {start: [0, 4.7], end: [7.6, 7.6]}, recipes: [{name: r, needs: {cam: 1}, duration: [1.5, 4]}]}
      next:  {after: [first], recipes: [{name: r, needs: {fly: 1}, duration: [0.2, 0.2]}]}
    """)
    late, first, nxt = s.task("late"), s.task("first"), s.task("next")
    assert late.start <= 4.7 and late.end == 7.6 and 1.5 <= late.end - late.start <= 4
    assert 0 <= nxt.start - first.end <= 0.3


def test_travel_is_rounded_up_to_the_grid_and_legs_to_the_millisecond():
    # 105 m at 10 m/s: 10.5 s; on a 0.1 s grid the task starts at 10.5, not 10 or 11
    _, s = solve("""
    tasks:
      look: {at: p, recipes: [{name: r, needs: {cam: 1}, duration: [0.1, 0.1]}]}
    """)
    assert s.task("look").start == 10.5
    (leg,) = s.travel
    assert leg.end == 10.5
    # a leg that is not a whole number of milliseconds is carried rounded up
    _, s = solve(
        """
    tasks:
      look: {at: p, recipes: [{name: r, needs: {cam: 1}, duration: [0.1, 0.1]}]}
    """,
        HEAD.replace("p: [105, 0]", "p: [100.0001, 0]"),
    )
    assert s.travel[0].end == 10.001 and s.task("look").start >= 10.0001


def test_the_plan_json_carries_milliseconds(tmp_path):
    f = tmp_path / "m.yaml"
    f.write_text(
        HEAD
        + textwrap.dedent("""
    tasks:
      a1: {recipes: [{name: r, needs: {cam: 1}, duration: [0.125, 0.125]}]}
      a2: {after: [a1], recipes: [{name: r, needs: {cam: 1}, duration: [1.3, 1.3]}]}
    """),
        encoding="utf-8",
    )
    out = gcs("plan", str(f), "--json", "--workers", "1", "--quiet", timeout=60)
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    times = {t["task"]: (t["start"], t["end"]) for t in d["tasks"]}
    assert times == {"a1": (0.0, 0.125), "a2": (0.125, 1.425)}
    assert d["makespan"] == 1.425


def test_resolution_sets_the_grid_and_rounds_bounds_inward_with_a_warning():
    m = mission("""
    resolution: 1
    tasks:
      look: {window: {start: [10.4, 30.6]}, recipes: [{name: r, needs: {cam: 1}, duration: [5, 5]}]}
    """)
    assert m.resolution == 1.0
    (w,) = m.warnings
    assert w.path == "tasks.look.window.start" and "planned as [11, 30]" in w.message
    s = plan(m, CFG)
    assert s.task("look").start == 11.0 and check(m, s) == []


def test_resolution_that_cannot_keep_a_duration_is_refused():
    with pytest.raises(MissionFileError) as e:
        mission("""
        resolution: 1
        tasks:
          look: {recipes: [{name: r, needs: {cam: 1}, duration: [20.5, 20.5]}]}
        """)
    (msg,) = str(e.value).splitlines()
    assert msg.startswith(
        "m.yaml:11: tasks.look.recipes[0].duration: duration [20.5, 20.5] holds no multiple of resolution 1 s"
    )


@pytest.mark.parametrize(
    "value, words",
    [
        ("0", "must be greater than 0"),
        ("0.0005", "whole number of milliseconds"),
        ("fast", "expected a number"),
        ("7200", "up to 3600"),
    ],
)
def test_a_bad_resolution_is_refused(value, words):
    with pytest.raises(MissionFileError) as e:
        mission(f"""
        resolution: {value}
        tasks:
          look: {{recipes: [{{name: r, needs: {{cam: 1}}, duration: 5}}]}}
        """)
    assert "resolution" in str(e.value) and words in str(e.value)


def test_a_time_finer_than_a_millisecond_is_refused_with_the_way_out():
    with pytest.raises(MissionFileError) as e:
        mission("""
        tasks:
          look: {window: {start: [10.0004, 30]}, recipes: [{name: r, needs: {cam: 1}, duration: 5}]}
        """)
    msg = str(e.value)
    assert msg.startswith("m.yaml:10: tasks.look.window.start[0]: 10.0004 s is finer than a millisecond")
    assert "resolution:" in msg


def test_the_grid_is_the_coarsest_that_keeps_every_time():
    assert (
        time_grid_ms(
            mission("""
    tasks:
      look: {recipes: [{name: r, needs: {cam: 1}, duration: [5, 10]}]}
    """)
        )
        == 1000
    )
    m = mission("""
    tasks:
      look: {max_latency: 0.25, window: {end: [0, 100.5]}, recipes: [{name: r, needs: {cam: 1}, duration: 5}]}
    """)
    assert time_grid_ms(m) == 250 and m.resolution == 0.25
