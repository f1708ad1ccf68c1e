"""The same file, limits and seed give the same plan every time: with 2 workers (the CLI's default),
and with the machine busy. Ties between optimal plans were broken by thread timing: paper.yaml gave
one of two optimal plans (scout by a and b, or by a alone) and TIES one of several ways round."""

from __future__ import annotations

import json
import subprocess
import sys
from contextlib import contextmanager

import pytest

from missions import parse_mission
from missions.planner import PlannerConfig, plan

# three identical copters, four symmetric targets, each done by one copter or two together
TIES = """\
mission: ties
origin: {lat: 43.5, lon: 1.4}
map:
  points: {base: [0, 0], w: [-300, 0], e: [300, 0], n: [0, 300], s: [0, -300]}
vehicles:
  a: {kind: copter, sysid: 1, start: base, speed: 10, services: {fly: 1, cam: 1}}
  b: {kind: copter, sysid: 2, start: base, speed: 10, services: {fly: 1, cam: 1}}
  c: {kind: copter, sysid: 3, start: base, speed: 10, services: {fly: 1, cam: 1}}
tasks:
  tw: {at: w, recipes: [{name: look, needs: {cam: 1}, duration: [20, 40]}, {name: pair, needs: {cam: 2}, duration: 10}]}
  te: {at: e, recipes: [{name: look, needs: {cam: 1}, duration: [20, 40]}, {name: pair, needs: {cam: 2}, duration: 10}]}
  tn: {at: n, recipes: [{name: look, needs: {cam: 1}, duration: [20, 40]}, {name: pair, needs: {cam: 2}, duration: 10}]}
  ts: {at: s, recipes: [{name: look, needs: {cam: 1}, duration: [20, 40]}, {name: pair, needs: {cam: 2}, duration: 10}]}
  meet: {at: base, after: [tw, te, tn, ts], recipes: [{name: m, needs: {fly: 3}, duration: 5}]}
"""

RUNS = 12
CONFIG = PlannerConfig(time_limit=10, workers=2, seed=0)  # the CLI's defaults


@contextmanager
def busy(n: int = 2):
    """Processes that keep every core busy while the planner's threads run."""
    spinners = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(n)]
    try:
        yield
    finally:
        for p in spinners:
            p.kill()
            p.wait()


def _key(mission) -> str:
    s = plan(mission, CONFIG)
    assert (s.status, s.stats["reproducible"]) == ("optimal", True), s.stats
    d = s.to_dict()
    d.pop("solve_seconds")
    return json.dumps(d, sort_keys=True)


@pytest.fixture(params=["ties", "paper"])
def tied(request, paper_mission):
    return parse_mission(TIES) if request.param == "ties" else paper_mission


def test_one_plan_every_time_with_two_workers(tied):
    assert len({_key(tied) for _ in range(RUNS)}) == 1


def test_one_plan_every_time_on_a_busy_machine(tied):
    quiet = _key(tied)
    with busy():
        plans = {_key(tied) for _ in range(RUNS)}
    assert plans == {quiet}


def test_gcs_plan_prints_the_same_plan_each_run(tmp_path):
    f = tmp_path / "ties.yaml"
    f.write_text(TIES, encoding="utf-8")
    outs = set()
    for _ in range(3):
        out = subprocess.run(
            [sys.executable, "-m", "gcs.cli", "plan", str(f), "--json", "--quiet"],
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert out.returncode == 0, out.stderr
        d = json.loads(out.stdout)
        d.pop("solve_seconds")
        outs.add(json.dumps(d, sort_keys=True))
    assert len(outs) == 1
