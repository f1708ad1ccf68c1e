"""A vehicle's steps and mission items from the plan net: walk its token from start to end.

At every synchronisation transition the vehicle takes part in, it holds (NAV_LOITER_UNLIM) until
the GCS fires the transition; a transit place is a drive or flight along the planned path; a task
place is its service actions and a wait for the task's duration. A task the vehicle serves
while its token sits in another place at the same point (camera and radio at once) adds its
services to that place's work. A vehicle whose token forked over tasks at once with different spans
serves, between two of its transitions, every task its token is in.
"""

from __future__ import annotations

from collections.abc import Mapping

from shapely.geometry import Polygon
from shapely.ops import unary_union

from missions.model import Mission
from missions.net.petri import PlanNet
from missions.schedule import Schedule
from missions.survey.lanes import HOLE_MARGIN, Pattern, way_round
from missions.survey.pieces import layout_of
from missions.survey.runs import piece_patterns, runs_of
from vehicles.builder import Frame, build_items, service_action
from vehicles.items import MissionItem
from vehicles.kinds import ServiceAction, kind_of
from vehicles.steps import Goto, Hold, Step, Sweep, Waypoint, Work


def _waypoint(mission: Mission, name: str) -> Waypoint:
    east, north = mission.map.points[name]
    return Waypoint(name=name, east=east, north=north)


def steps_for(net: PlanNet, mission: Mission, schedule: Schedule, vehicle: str) -> list[Step]:
    """The vehicle's steps in time order, each naming the net place or transition it serves."""
    g = net.graph
    here = [p for p, cs in net.initial.items() if vehicle in cs]
    units = {t.task: t.agents.get(vehicle, {}) for t in schedule.tasks if vehicle in t.agents}
    side = [p for p in net.places if net.place(p).kind == "task" and vehicle in net.place(p).side]
    steps: list[Step] = []
    sweeps = _sweeps(mission, schedule, vehicle)
    seen: set[str] = set()
    marked = set(here)

    def nexts() -> set[str]:
        # a join waits for every lane of the vehicle's forked token
        ts = {
            t
            for p in marked
            for t in g.successors(p)
            if vehicle in g.edges[p, t]["colours"]
            and {q for q in g.predecessors(t) if vehicle in g.edges[q, t]["colours"]} <= marked
        }
        return ts - seen

    while True:
        ts = nexts()
        if not ts:
            return _round_holes(mission, vehicle, steps)
        tid = min(ts, key=lambda t: (net.transition(t).time, t))
        seen.add(tid)
        steps.append(Hold(ref=tid))
        here = sorted(p for p in g.successors(tid) if vehicle in g.edges[tid, p]["colours"])
        marked -= {q for q in g.predecessors(tid) if vehicle in g.edges[q, tid]["colours"]}
        marked |= set(here)
        works = []
        for pid in here:
            info = net.place(pid)
            if len(info.path) > 1:
                steps.append(Goto(ref=pid, way=tuple(_waypoint(mission, n) for n in info.path[1:])))
            if info.kind == "task":
                works.append(pid)
        lanes = len({(net.place(p).start, net.place(p).end) for p in marked}) > 1
        if lanes:
            # until its next transition the vehicle serves every task its token is in
            ahead = nexts()
            works = sorted((p for p in marked if net.place(p).kind == "task"), key=lambda p: (net.place(p).start, p))
            if not works or not ahead:
                continue
            start, end = net.transition(tid).time, min(net.transition(t).time for t in ahead)
        elif works:
            start, end = min(net.place(p).start for p in works), max(net.place(p).end for p in works)
        else:
            continue
        at = net.place(works[0]).at
        beside = [p for p in side if net.place(p).at == at and net.place(p).start < end and net.place(p).end > start]
        if not lanes:
            # the vehicle stays until the tasks it serves beside its own are over too
            end = max([end] + [net.place(p).end for p in beside])
        services: dict[str, int] = {}
        for pid in works + beside:
            for s, n in units.get(net.place(pid).task or "", {}).items():
                services[s] = max(services.get(s, 0), n)
        label = ", ".join(net.place(p).task or p for p in works)
        task = net.place(works[0]).task or ""
        if task in sweeps:
            _sweep(steps, works[0], task, sweeps[task], label)
        else:
            steps.append(Work(ref=works[0], services=services, duration=end - start, label=label))


def _sweeps(mission: Mission, schedule: Schedule, vehicle: str) -> dict[str, Pattern]:
    """The survey pieces the vehicle flies, each with its share of the run it belongs to."""
    out: dict[str, Pattern] = {}
    if not mission.surveys:
        return out
    for survey, runs in runs_of(mission, schedule.tasks).items():
        for run in runs:
            if vehicle not in run[0].agents:
                continue
            ks = [mission.tasks[st.task].piece[1] for st in run]  # type: ignore[index]
            for st, p in zip(run, piece_patterns(layout_of(mission, survey), vehicle, ks), strict=True):
                out[st.task] = p
    return out


def _round_holes(mission: Mission, vehicle: str, steps: list[Step]) -> list[Step]:
    """A copter's legs in a mission with survey areas pass round the areas' holes (not to be flown over),
    the shorter way at the margin the lanes keep; a rover keeps to its roads."""
    v = mission.vehicles[vehicle]
    holes = [Polygon(h) for a in mission.areas.values() for h in a.holes]
    if v.kind != "copter" or not holes or not mission.surveys:
        return steps
    kept = unary_union(holes).buffer(HOLE_MARGIN)
    at = mission.map.points[v.start]
    out: list[Step] = []
    for step in steps:
        if isinstance(step, Goto):
            way: list[Waypoint] = []
            for w in step.way:
                ring = way_round(at, (w.east, w.north), kept)
                way += [Waypoint(name=f"{w.name}~{i}", east=e, north=n) for i, (e, n) in enumerate(ring, start=1)]
                way.append(w)
                at = (w.east, w.north)
            step = Goto(ref=step.ref, way=tuple(way))
        elif isinstance(step, Sweep) and step.way:
            at = (step.way[-1][0].east, step.way[-1][0].north)
        out.append(step)
    return out


def _sweep(steps: list[Step], ref: str, task: str, p: Pattern, label: str) -> None:
    """A piece's lanes in place of a wait: camera on at each lane's start, off at its end; the leg that led
    to the piece's point goes straight to where its pattern starts instead."""
    back = len(steps) - 1
    while back >= 0 and isinstance(steps[back], Hold):
        back -= 1
    leg = steps[back] if back >= 0 else None
    if isinstance(leg, Goto) and leg.way and leg.way[-1].name == task and p.path:
        (e, n), last = p.path[0], leg.way[-1]
        steps[back] = Goto(ref=leg.ref, way=(*leg.way[:-1], Waypoint(name=last.name, east=e, north=n)))
    starts = {lane.start: lane.trigger for lane in p.lanes}
    ends = {lane.end for lane in p.lanes}
    way = []
    for i, (e, n) in enumerate(p.path):
        trigger = starts.get((e, n)) if (e, n) in starts else (0.0 if (e, n) in ends else None)
        way.append((Waypoint(name=f"{task}:{i}", east=e, north=n), trigger))
    steps.append(Sweep(ref=ref, way=tuple(way), label=label))


def _service_table(mission: Mission) -> dict[str, ServiceAction]:
    return {
        s: service_action(c.command, list(c.params), list(c.end_params) if c.end_params is not None else None)
        for s, c in mission.commands.items()
    }


def items_for(net: PlanNet, mission: Mission, schedule: Schedule, vehicle: str) -> tuple[MissionItem, ...]:
    """The vehicle's MAVLink mission items, seq 0 home, checked against what its kind executes."""
    v = mission.vehicles[vehicle]
    kind = kind_of(v.kind)
    frame = Frame(
        origin_lat=mission.origin.lat,
        origin_lon=mission.origin.lon,
        home=_waypoint(mission, v.start),
        altitude=v.altitude if v.altitude is not None else kind.cruise_altitude,
    )
    return build_items(kind, steps_for(net, mission, schedule, vehicle), frame, services=_service_table(mission))


def fleet_items(net: PlanNet, mission: Mission, schedule: Schedule) -> Mapping[str, tuple[MissionItem, ...]]:
    """Items for every vehicle of the mission (a vehicle with no task still gets home and its holds)."""
    return {name: items_for(net, mission, schedule, name) for name in mission.vehicles}
