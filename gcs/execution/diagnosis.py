"""Diagnosis (paper: which agents are in trouble, which tasks are impacted, where every agent is)
and the event class: predicted, identified or unidentified."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import cast

import networkx as nx

from gcs.execution.active import ActivePlan
from gcs.execution.monitor import Detection, DetectionKind, Progress
from gcs.execution.repairing import Failure
from missions.repair import FailureKind

AT_POINT_M = 8.0  # a vehicle this close to a map point is "at" it


@dataclass(frozen=True, kw_only=True)
class Diagnosis:
    event_class: str  # predicted | identified | unidentified
    event_name: str | None  # the mission event it matches (predicted / identified)
    failure: Failure
    vehicles: tuple[str, ...]  # in trouble
    direct: tuple[str, ...]  # tasks impacted directly
    downstream: tuple[str, ...]  # tasks impacted through precedence, latency or shared vehicles
    halted: tuple[str, ...]  # vehicles the reaction stops (those in trouble and their partners in `direct`)
    where: Mapping[str, Mapping[str, object]]  # vehicle -> {"places", "point", "east", "north"}

    def to_json(self) -> dict:
        return {
            "class": self.event_class,
            "event": self.event_name,
            "failure": _failure_json(self.failure),
            "vehicles": list(self.vehicles),
            "direct": list(self.direct),
            "downstream": list(self.downstream),
            "halted": list(self.halted),
            "where": {v: dict(w) for v, w in self.where.items()},
        }


def _failure_json(f: Failure) -> dict:
    return {
        k: (list(v) if isinstance(v, tuple) else v)
        for k, v in (
            ("kind", f.kind),
            ("vehicle", f.vehicle),
            ("service", f.service),
            ("task", f.task),
            ("road", f.road),
        )
        if v is not None
    }


def classify(plan: ActivePlan, det: Detection) -> tuple[str, str | None]:
    """Match a detection against the mission's prepared events."""
    for ev in plan.fleet.mission.events:
        if ev.kind != "identified":
            continue
        if (
            det.kind == DetectionKind.SERVICE_LOST
            and ev.affects_service
            and ev.affects_service == det.service
            and (ev.affects_vehicle is None or ev.affects_vehicle == det.vehicle)
        ):
            return "identified", ev.name
        if det.kind == DetectionKind.VEHICLE_LOST and ev.affects_vehicle == det.vehicle and ev.affects_service is None:
            return "identified", ev.name
    return "unidentified", None


def point_of(plan: ActivePlan, east: float, north: float) -> str | None:
    best, name = AT_POINT_M, None
    for p, (x, y) in plan.fleet.mission.map.points.items():
        d = math.hypot(x - east, y - north)
        if d <= best:
            best, name = d, p
    return name


def _vehicle_places(plan: ActivePlan, progress: Progress, v: str) -> frozenset[str]:
    seq = progress.current.get(v, 0)
    return plan.token_places(v, [t for t in plan.passed(v, seq) if t in progress.fired])


def diagnose(plan: ActivePlan, progress: Progress, det: Detection) -> Diagnosis:
    """Who is in trouble, which tasks are hit (directly and downstream) and where everyone is."""
    net, mission, schedule = plan.net, plan.fleet.mission, plan.fleet.schedule
    unfinished = [st for st in schedule.tasks if st.task not in progress.done]
    v = det.vehicle
    places = {u: _vehicle_places(plan, progress, u) for u in net.colours}
    here = plan.tasks_in(places.get(v, ())) if v else frozenset()
    here |= {t for t in progress.running if v and v in schedule.task(t).agents} if v else set()
    mine = [st for st in unfinished if v and v in st.agents]
    if det.kind == DetectionKind.VEHICLE_LOST:
        direct = [st.task for st in mine]
    elif det.kind == DetectionKind.SERVICE_LOST:
        direct = [st.task for st in mine if v and det.service in st.agents[v]]
    elif det.kind == DetectionKind.LATE and det.task:
        direct = [det.task]
    elif det.kind in (DetectionKind.ROAD_BLOCKED, DetectionKind.BATTERY_LOW):
        running = [t for t in here if t not in progress.done]
        nxt = sorted(mine, key=lambda st: st.start)[:1]
        direct = running or [st.task for st in nxt]
    else:
        direct = sorted(here)
    direct = sorted(dict.fromkeys(direct), key=lambda t: schedule.task(t).start)
    task_of = {p: task for p in net.places if (task := net.place(p).task)}
    down: set[str] = set()
    for t in direct:
        # through the net (shared vehicles, synchronisation) and through precedence / latency
        for p in (p for p, task in task_of.items() if task == t):
            down |= {task_of[q] for q in nx.descendants(net.graph, p) if q in task_of}
        down |= _successors(mission, t)
    downstream = sorted((down - set(direct)) & {st.task for st in unfinished}, key=lambda t: schedule.task(t).start)
    cls, name = classify(plan, det)
    failure = Failure(
        kind=cast("FailureKind", det.kind.value),  # the same word: a Failure is missions', of plain strings
        vehicle=v,
        service=det.service,
        task=det.task
        or (direct[0] if det.kind in (DetectionKind.SERVICE_LOST, DetectionKind.LATE) and direct else None),
        road=det.road,
    )
    trouble = [v] if v else []
    partners = {a for t in direct for a in schedule.task(t).agents if t in progress.running or t in here}
    halted = sorted(
        (set(trouble) | partners) - progress.lost - ({v} if det.kind == DetectionKind.VEHICLE_LOST else set())
    )
    where = {}
    for u in net.colours:
        e, n = progress.positions.get(u, (None, None))
        where[u] = {
            "places": sorted(places[u]),
            "point": point_of(plan, e, n) if e is not None and n is not None else None,
            "east": None if e is None else round(e, 1),
            "north": None if n is None else round(n, 1),
        }
    return Diagnosis(
        event_class=cls,
        event_name=name,
        failure=failure,
        vehicles=tuple(trouble),
        direct=tuple(direct),
        downstream=tuple(downstream),
        halted=tuple(halted),
        where=where,
    )


def _successors(mission, task: str) -> set[str]:
    out: set[str] = set()
    todo = [task]
    while todo:
        t = todo.pop()
        for name, other in mission.tasks.items():
            if t in other.after and name not in out:
                out.add(name)
                todo.append(name)
    return out


def operator_failure(plan: ActivePlan, progress: Progress, who: str | Sequence[str] | None) -> Failure:
    """The operator's replan as what it is, the operator asking (missions.repair's operator_replan): of the
    unfinished tasks they named, a vehicle's or a subteam's unfinished tasks, or (None) everything unfinished.
    KeyError for a name that is no task, vehicle or subteam."""
    if who is None:
        return Failure(kind="operator_replan")
    tasks = {t.task: t for t in plan.fleet.schedule.tasks if t.task not in progress.done}
    mission = plan.fleet.mission
    scope: list[str] = []
    for n in [who] if isinstance(who, str) else list(who):
        if n in mission.tasks:
            scope += [n] if n in tasks else []
        elif n in mission.vehicles or n in plan.team.subteams:
            crew = set(plan.vehicles_of(n))
            scope += sorted(t for t, st in tasks.items() if crew & set(st.agents))
        else:
            raise KeyError(f"no task, vehicle or subteam {n!r}")
    return Failure(kind="operator_replan", scope=tuple(dict.fromkeys(scope)))
