"""Infeasibility in the operator's words: conflicts visible without solving, else an unsat core of guarded constraints."""

from __future__ import annotations

from ortools.sat.python import cp_model as cp

from missions.model import Mission, Vehicle
from missions.planner.config import Boundary, PlannerConfig
from missions.planner.model import PlanModel
from missions.planner.solver import new_solver
from missions.travel import TravelModel


def explain_infeasibility(
    mission: Mission, config: PlannerConfig, boundary: Boundary | None = None, travel: TravelModel | None = None
) -> tuple[str, ...]:
    """Name a set of constraints that cannot hold together, in the operator's words."""
    travel = travel or TravelModel(mission)
    static = static_conflicts(mission, boundary, travel)
    if static:
        return static
    model = PlanModel(mission, config, boundary, explain=True, travel=travel)
    model.m.add_assumptions(model.guard_lits)
    solver = new_solver(PlannerConfig(time_limit=max(5.0, config.time_limit), workers=1, seed=config.seed))
    status = solver.solve(model.m)
    if status != cp.INFEASIBLE:
        return ("the constraints conflict only in combination; no smaller explanation was found in time",)
    core = solver.sufficient_assumptions_for_infeasibility()
    words = [model.guards[i] for i in core if i in model.guards]
    if not words:
        return ("vehicle capacities (service units and colours) cannot hold every required task at once",)
    return tuple(words)


def static_conflicts(
    mission: Mission, boundary: Boundary | None = None, travel: TravelModel | None = None
) -> tuple[str, ...]:
    """Conflicts visible without solving: a required task no recipe of which the fleet can serve,
    naming the services each recipe misses."""
    boundary = boundary or Boundary()
    fixed = {f.task for f in boundary.fixed}
    travel = travel or TravelModel(mission)
    out = []
    for name in mission.required_tasks():
        t = mission.tasks[name]
        if name in fixed:
            continue
        reasons = []
        for r in t.recipes:
            short = []
            for s, need in r.needs.items():
                offered = sum(v.services.get(s, 0) for v in mission.vehicles.values())
                have = sum(
                    v.services.get(s, 0)
                    for n, v in mission.vehicles.items()
                    if r.open_to(n)
                    and (t.at is None or _can_reach(travel, v, boundary.vehicle_at.get(n, (v.start, 0.0))[0], t.at))
                )
                if not offered:
                    short.append(f"{s} (no vehicle offers it)")
                elif have < need:
                    fenced = [
                        f"{n}: {why}"
                        for n, v in mission.vehicles.items()
                        if v.services.get(s, 0)
                        and t.at is not None
                        and (why := travel.blocked(v, boundary.vehicle_at.get(n, (v.start, 0.0))[0], t.at))
                    ]
                    short.append(
                        f"{s} {need} needed, {have} can get there"
                        + (f" (geofence: {'; '.join(fenced)})" if fenced else "")
                    )
            if not short:
                break
            reasons.append(f"recipe '{r.name}' needs " + "; ".join(short))
        else:
            out.append(f"task '{t.name}' is required and no recipe of it can be served: " + " | ".join(reasons))
    return tuple(sorted(out))


def _can_reach(travel: TravelModel, v: Vehicle, where: str | None, to: str) -> bool:
    return where is None or travel.seconds(v, where, to) is not None
