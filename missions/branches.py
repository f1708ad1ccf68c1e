"""Predicted events (paper: alternative branches of the team plan): the course to switch to when one occurs.

For a predicted event on task T with alternative tasks A, the branch is the plan of the rest of the
mission once T's outcome is known (at T's planned end, the choice point): everything begun by then
keeps its entry, the travel of the plan so far is kept too, the tasks of A become required (a root
goal of the branch), and the planner (missions.planner) schedules the rest from where each vehicle
really is at the choice point: at a point, or part-way along the leg it is on (a temporary point, as
a repair makes one). A branch that cannot fit from there is reported, not assumed. The controller
switches to it when the outcome is observed, uploading only the vehicles whose items differ.
"""

from __future__ import annotations

from dataclasses import replace

from missions.errors import ElaiaError, PlanningError
from missions.model import Goal, Mission
from missions.planner import Boundary, PlannerConfig, plan
from missions.repair import past_legs
from missions.repair.subproblem import add_point, locate
from missions.schedule import Schedule

EPS = 1e-6


def branch_plans(
    mission: Mission,
    schedule: Schedule,
    config: PlannerConfig | None = None,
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
        try:
            alt, alt_mission = branch(mission, schedule, ev.name, tau, config)
        except ElaiaError as e:
            missing[ev.name] = str(e)
            continue
        out[ev.name] = (alt, alt_mission)
    return out, missing


def branch(
    mission: Mission,
    schedule: Schedule,
    event: str,
    tau: float,
    config: PlannerConfig | None = None,
) -> tuple[Schedule, Mission]:
    """The plan of predicted event `event`'s alternative course from the choice point `tau`."""
    ev = next(e for e in mission.events if e.name == event)
    fixed = tuple(t for t in schedule.tasks if t.start < tau - EPS or t.end <= tau + EPS)
    tasks = {n: replace(t, optional=False) if n in ev.alternative else t for n, t in mission.tasks.items()}
    goals = dict(mission.goals)
    if ev.alternative:
        name = f"{ev.name} (branch)"
        goals[name] = Goal(name=name, op="all", children=tuple(ev.alternative))
    alt_mission = replace(mission, tasks=tasks, goals=goals)
    # where each vehicle is at the choice point, from the plan so far (its legs, its tasks)
    at: dict[str, tuple[str | None, float]] = {}
    cut: dict[str, str | None] = {}
    places = []
    for v in mission.vehicles:
        where = locate(mission, schedule, v, tau, at_point={}, positions={})
        point = where.point
        if point is None:
            assert where.xy is not None  # locate gives a point or a position
            alt_mission, point = add_point(alt_mission, v, where, tau)
            places.append(
                f"{v} between {where.segment[0]} and {where.segment[1]}"
                if where.segment
                else f"{v} at ({where.xy[0]:.0f}, {where.xy[1]:.0f})"
            )
        else:
            places.append(f"{v} at {point}")
        at[v], cut[v] = (point, tau), point
    boundary = Boundary(fixed=fixed, not_before=tau, vehicle_at=at, fixed_are_past=True)
    try:
        alt = plan(alt_mission, replace(config or PlannerConfig(), explain=True, on_solution=None), boundary=boundary)
    except PlanningError as e:
        first = str(e).splitlines()[0]
        raise PlanningError(
            f"from where the vehicles are at {tau:g} s ({', '.join(places)}): {first}",
            status=e.status,
            conflicts=e.conflicts,
        ) from e
    # the legs driven or flown by tau (the one under way cut where the vehicle is), then the branch's
    travel = []
    for v in mission.vehicles:
        mine = sorted((leg for leg in schedule.travel if leg.agent == v), key=lambda leg: leg.start)
        where = locate(mission, schedule, v, tau, at_point={}, positions={})
        travel += past_legs(mine, where, cut[v], tau)
    travel += alt.travel
    return replace(alt, travel=tuple(sorted(travel, key=lambda leg: (leg.start, leg.agent)))), alt_mission
