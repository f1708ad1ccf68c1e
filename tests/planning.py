"""The planner as the planning tests run it: pinned (one worker, seed 0, 10 s), every plan re-checked by the
independent checker (tests/plan_checker.py)."""

from __future__ import annotations

from missions.model import Mission
from missions.planner import PlannerConfig, plan
from missions.schedule import Schedule
from tests.plan_checker import check

CFG = PlannerConfig(time_limit=10, workers=1, seed=0)


def checked_plan(mission: Mission) -> Schedule:
    """The mission's plan under CFG, asserted to break none of its constraints."""
    s = plan(mission, CFG)
    assert check(mission, s) == []
    return s
