"""Contingency plans: a ready repair per identified event of the mission, at the worst moment for it."""

from __future__ import annotations

from collections.abc import Mapping

from missions.errors import PlanningError
from missions.model import Mission
from missions.net.hierarchy import TeamPlan
from missions.planner import PlannerConfig
from missions.repair.result import RepairResult
from missions.repair.scope import repair
from missions.repair.values import Failure, state_at
from missions.schedule import Schedule


def contingencies(
    mission: Mission, schedule: Schedule, plan: TeamPlan, config: PlannerConfig | None = None
) -> Mapping[str, RepairResult]:
    """A ready-to-instantiate repair per identified event, keyed `event@vehicle` (and `event` for the first hit).

    The event is assumed at the worst moment: the start of the first task it hits, so that every
    use of the lost service or vehicle from then on is exposed and the hit task restarts. An event
    that no repair survives has no entry (the controller falls back to the generic reaction).
    """
    out: dict[str, RepairResult] = {}
    for ev in mission.events:
        if ev.kind != "identified" or (ev.affects_service is None and ev.affects_vehicle is None):
            continue
        if ev.affects_service is not None:
            users = (
                [ev.affects_vehicle]
                if ev.affects_vehicle
                else sorted({v for t in schedule.tasks for v, u in t.agents.items() if u.get(ev.affects_service)})
            )
        else:
            assert ev.affects_vehicle is not None  # skipped above when it names neither a service nor a vehicle
            users = [ev.affects_vehicle]
        firsts: list[tuple[float, str]] = []
        for v in users:
            if ev.affects_service is not None:
                failure = Failure(kind="service_lost", vehicle=v, service=ev.affects_service)
                uses = [t.start for t in schedule.tasks if t.agents.get(v, {}).get(ev.affects_service)]
            else:
                failure = Failure(kind="vehicle_lost", vehicle=v)
                uses = [t.start for t in schedule.tasks if v in t.agents]
            if not uses:
                continue
            moment = min(uses)
            try:
                out[f"{ev.name}@{v}"] = repair(mission, schedule, plan, failure, state_at(schedule, moment), config)
            except PlanningError:
                continue
            firsts.append((moment, v))
        if firsts:
            out[ev.name] = out[f"{ev.name}@{min(firsts)[1]}"]
    return out
