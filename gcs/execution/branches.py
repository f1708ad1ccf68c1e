"""Predicted events (paper: alternative branches of the team plan): the course to switch to when one occurs.

For a predicted event on task T with alternative tasks A, the branch is the plan of the rest of the
mission once T's outcome is known (at T's planned end): everything begun by then keeps its entry, the
tasks of A become required, and the planner (missions.planner) schedules the rest after it (the
fixed tasks and the travel between located tasks place each vehicle). The controller switches to it when the outcome is observed, uploading only the
vehicles whose items differ.
"""

from __future__ import annotations

from dataclasses import replace

from missions.errors import ElaiaError
from missions.model import Mission
from missions.planner import Boundary, PlannerConfig, plan
from missions.schedule import Schedule

EPS = 1e-6


def branch_plans(mission: Mission, schedule: Schedule, config: PlannerConfig | None = None,
                 ) -> tuple[dict[str, tuple[Schedule, Mission]], dict[str, str]]:
    """(event -> (schedule, mission) of its alternative course, event -> why it has none)."""
    out: dict[str, tuple[Schedule, Mission]] = {}
    missing: dict[str, str] = {}
    for ev in mission.events:
        if ev.kind != "predicted" or ev.task is None:
            continue
        try:
            tau = schedule.task(ev.task).end
        except KeyError:
            missing[ev.name] = f"its task {ev.task} is not in the plan"
            continue
        fixed = tuple(t for t in schedule.tasks if t.start < tau - EPS or t.end <= tau + EPS)
        tasks = {n: replace(t, optional=False) if n in ev.alternative else t for n, t in mission.tasks.items()}
        alt_mission = replace(mission, tasks=tasks)
        try:
            alt = plan(alt_mission, replace(config or PlannerConfig(), explain=False, on_solution=None),
                       boundary=Boundary(fixed=fixed, not_before=tau))
        except ElaiaError as e:
            missing[ev.name] = str(e)
            continue
        out[ev.name] = (alt, alt_mission)
    return out, missing
