"""One attempt: the sub-problem of a scope rebuilt from where its vehicles are and what they have left, then solved."""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import replace

from missions.errors import PlanningError
from missions.planner import PlannerConfig
from missions.planner import plan as solve
from missions.repair.failure import Context, consumes
from missions.repair.result import Outcome, merge
from missions.repair.subproblem import EPS, SubProblem, Where, add_point, back_off, build, locate
from missions.schedule import Schedule, ScheduledTask


def _budget(ctx: Context, v: str, scope: frozenset[str], kept: Mapping[str, ScheduledTask]) -> dict[str, float]:
    veh = ctx.repaired.vehicles[v]
    if ctx.failure.kind == "battery_low" and v == ctx.failure.vehicle:
        return {res: 0.0 for res in veh.consumables}
    state = ctx.state
    told = state.consumed.get(v, {})
    out = {}
    for res, amount in veh.consumables.items():
        if res in told:
            used = float(told[res])
            ahead = [t for t in kept.values() if t.task not in state.done]
        else:
            used = sum(
                consumes(ctx.mission, t).get(res, 0.0)
                for t in ctx.schedule.tasks
                if v in t.agents and (t.task in state.done or t.task in state.running)
            )
            ahead = [t for t in kept.values() if t.task not in state.done and t.task not in state.running]
        used += sum(consumes(ctx.mission, t).get(res, 0.0) for t in ahead if v in t.agents and t.task not in scope)
        out[res] = amount - used
    return out


def _whereabouts(ctx: Context, v: str) -> tuple[Where, float]:
    """Where v is and from when the sub-problem may move it, on the planner's whole-second grid.

    The planner starts a vehicle at ceil(ready) and rounds travel up; from a fractional `now` that
    would lose up to a second per leg, or gain one against the real travel time. So the vehicle
    starts at the whole second before `now`, from where it was (or would have been) then.
    """
    state = ctx.state
    whole = float(math.floor(state.now))
    reported = v in state.at_point or v in state.positions
    where = locate(
        ctx.mission,
        ctx.schedule,
        v,
        state.now if reported else whole,
        at_point=state.at_point,
        positions=state.positions,
    )
    if not reported or where.point is not None or state.now == whole:
        return where, whole
    if where.segment is None:
        return where, state.now  # no way back to step along: the planner rounds the start up
    veh = ctx.mission.vehicles[v]
    return back_off(ctx.mission, where, (state.now - whole) * veh.speed, veh.kind), whole


def _start(
    ctx: Context, v: str, where: Where, point: str | None, ready: float, kept: Mapping[str, ScheduledTask]
) -> tuple[str, float]:
    now = ctx.state.now
    running = [
        t
        for t in kept.values()
        if v in t.agents and t.task not in ctx.state.done and t.start < now - EPS and t.at is not None
    ]
    if running:
        first = min(running, key=lambda t: t.start)
        assert first.at is not None  # running is filtered on tasks with a point
        return first.at, min(ready, first.start)
    if where.point is not None:
        return where.point, ready
    assert point is not None  # attempt adds a point for a vehicle between two
    return point, ready


def attempt(
    ctx: Context,
    scope: frozenset[str],
    crew: frozenset[str],
    config: PlannerConfig,
    hint: Schedule | None,
    release: bool = False,
) -> tuple[str, Outcome | None, float]:
    """Re-solve `scope` with `crew`, warm-started from `hint`'s entries for the scope (None: no hint)."""
    kept = {n: t for n, t in ctx.entries.items() if n not in scope}
    mission = ctx.repaired
    located: dict[str, tuple[Where, str | None]] = {}
    ready: dict[str, float] = {}
    for v in sorted(crew):
        where, ready[v] = _whereabouts(ctx, v)
        point = None
        if where.point is None:
            mission, point = add_point(mission, v, where, ctx.state.now)
        located[v] = (where, point)
    start = {v: _start(ctx, v, w, p, ready[v], kept) for v, (w, p) in located.items()}
    budget = {v: _budget(ctx, v, scope, kept) for v in crew}
    services = {v: mission.vehicles[v].services for v in crew}
    sub: SubProblem | None = build(
        mission,
        hint or ctx.schedule,
        scope_tasks=scope,
        scope_vehicles=crew,
        kept=kept,
        done=frozenset(ctx.state.done),
        now=ctx.state.now,
        start=start,
        budget=budget,
        services=services,
        release=release,
    )
    if sub is None:
        return "infeasible", None, 0.0
    started = time.perf_counter()
    try:
        solved = solve(sub.mission, config, boundary=sub.boundary, hint=sub.hint if hint is not None else None)
    except PlanningError as e:
        return e.status, None, time.perf_counter() - started
    seconds = time.perf_counter() - started
    return solved.status, merge(ctx, mission, scope, crew, solved, located, seconds), seconds


def quiet_config(config: PlannerConfig | None) -> PlannerConfig:
    return replace(config or PlannerConfig(), explain=False, on_solution=None)
