"""Schedule → PlanNet: recipe executions and per-vehicle transits as places, fused synchronisation points
as transitions, one coloured token per vehicle.

Each vehicle's token goes from its start place through transits and tasks to its end place (ids:
`ids.py`; the places: `timeline.py`; their changes into transitions: `fuse.py`). A transition groups every vehicle change that happens together: the vehicles leaving a task at its end and those joining the
next task at its start are one synchronisation point when the schedule makes them coincide. A vehicle
doing several tasks at once keeps its token in one of them and is a *side* participant of the others;
when each of those tasks needs its token, it forks into lanes, one per task at a time, and joins again.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from missions.errors import NetError
from missions.model import Mission
from missions.net import ids
from missions.net.fuse import Change, changes_of, fuse
from missions.net.petri import PlaceInfo, PlanNet, TransitionInfo, make_net
from missions.net.timeline import EPS, Lanes, Seg, Step, primaries, same_step, segs_of, step_end, step_start, timeline
from missions.schedule import Schedule


def build_net(
    schedule: Schedule, mission: Mission | None = None, *, branches: Mapping[str, Schedule] | None = None
) -> PlanNet:
    """The plan net of a schedule; `branches` maps a predicted event to the schedule of its alternative.

    An alternative schedule shares the executed prefix with `schedule` up to the end of the event's
    task; the vehicles whose course differs afterwards get a second branch from their place at that
    moment (the choice places), tagged with the event's name.
    """
    for sch in (schedule, *(branches or {}).values()):
        _validate(sch)
    vehicles = _vehicles(schedule, mission, branches)
    primary = primaries(schedule)
    main = {v: timeline(schedule, v, primary, mission, branch=None) for v in vehicles}
    places: dict[str, PlaceInfo] = {}
    for steps in main.values():
        for step in steps:
            for s in segs_of(step):
                places[s.pid] = s.info
    changes = [ch for v, steps in main.items() for ch in changes_of(v, steps)]
    transitions: dict[str, TransitionInfo] = {}
    arcs: list[tuple[str, str, frozenset[str]]] = []
    fuse(changes, None, places, transitions, arcs)
    choices: dict[str, tuple[str, ...]] = {}
    for event, alt in (branches or {}).items():
        choices[event] = _add_branch(event, alt, schedule, mission, vehicles, main, places, transitions, arcs)
    initial = {segs_of(main[v][0])[0].pid: frozenset({v}) for v in vehicles}
    return make_net(
        places=places, transitions=transitions, arcs=arcs, initial=initial, mission=schedule.mission, choices=choices
    )


def _validate(schedule: Schedule) -> None:
    """Refuse schedules no plan net can stand for, naming what is wrong."""
    seen: set[str] = set()
    for t in schedule.tasks:
        if t.task in seen:
            raise NetError(f"task {t.task} is scheduled twice")
        seen.add(t.task)
        if not t.agents:
            raise NetError(f"task {t.task} has no vehicle")
        if not (math.isfinite(t.start) and math.isfinite(t.end)) or t.end < t.start or t.start < 0:
            raise NetError(f"task {t.task}: bad time span {t.start!r}–{t.end!r}")
    for leg in schedule.travel:
        if not (math.isfinite(leg.start) and math.isfinite(leg.end)) or leg.end < leg.start:
            raise NetError(f"travel of {leg.agent}: bad time span {leg.start!r}–{leg.end!r}")
    if not math.isfinite(schedule.makespan):
        raise NetError(f"bad makespan {schedule.makespan!r}")


def _vehicles(schedule: Schedule, mission: Mission | None, branches: Mapping[str, Schedule] | None) -> tuple[str, ...]:
    names = set(schedule.agents())
    for alt in (branches or {}).values():
        names |= set(alt.agents())
    if mission is not None:
        unknown = names - set(mission.vehicles)
        if unknown:
            raise NetError(f"the schedule uses vehicles the mission does not list: {sorted(unknown)}")
        names |= set(mission.vehicles)
    return tuple(sorted(names))


def _add_branch(
    event: str,
    alt: Schedule,
    schedule: Schedule,
    mission: Mission | None,
    vehicles: tuple[str, ...],
    main: Mapping[str, list[Step]],
    places: dict[str, PlaceInfo],
    transitions: dict[str, TransitionInfo],
    arcs: list[tuple[str, str, frozenset[str]]],
) -> tuple[str, ...]:
    """Add the alternative course of a predicted event; returns its choice places."""
    if mission is None:
        raise NetError("branches need the mission, to find each predicted event's task")
    ev = next((e for e in mission.events if e.name == event), None)
    if ev is None or ev.kind != "predicted" or not ev.task:
        raise NetError(f"{event!r} is not a predicted event with a task in mission {mission.name}")
    try:
        uncertain = schedule.task(ev.task)
    except KeyError:
        raise NetError(f"event {event}: its task {ev.task} is not scheduled in the main plan") from None
    tau = uncertain.end
    alt_primary = primaries(alt)
    alt_main = {v: timeline(alt, v, alt_primary, mission, branch=None) for v in vehicles}

    def diverges(v: str) -> bool:
        m, a = main[v], alt_main[v]
        return len(m) != len(a) or not all(same_step(x, y) for x, y in zip(m, a, strict=True))

    div = set(uncertain.agents) | {v for v in vehicles if diverges(v)}
    # a vehicle sharing a later task with a diverging one has to follow the same branch
    grow = True
    while grow:
        grow = False
        for s in (schedule, alt):
            for t in s.tasks:
                # tasks ending right at the decision count too: their vehicles leave them together
                if t.end > tau - EPS and set(t.agents) & div and not set(t.agents) <= div:
                    div |= set(t.agents)
                    grow = True
    choice_places: list[str] = []
    changes: list[Change] = []
    for v in sorted(div):
        m, a = main[v], alt_main[v]
        # the choice place holds v when the event's outcome is known: its first place lasting until
        # that moment; everything before it is the shared, executed prefix
        j = next((i for i, step in enumerate(m) if step_end(step) >= tau - EPS), len(m) - 1)
        for i in range(j):
            if i >= len(a) or not same_step(m[i], a[i]):
                raise NetError(
                    f"event {event}: the alternative does not share {v}'s executed prefix "
                    f"({segs_of(m[i])[0].pid}, done by {step_end(m[i]):g}, differs)"
                )
        if (
            j >= len(a)
            or [x.pid for x in segs_of(m[j])] != [x.pid for x in segs_of(a[j])]
            or abs(step_start(m[j]) - step_start(a[j])) > EPS
        ):
            raise NetError(
                f"event {event}: the alternative does not share {v}'s executed prefix "
                f"(it changes {segs_of(m[j])[0].pid}, begun at {step_start(m[j]):g} before the event)"
            )
        here, rest = m[j], a[j + 1 :]
        if isinstance(here, Lanes):
            raise NetError(
                f"event {event}: its outcome is known while {v} does several tasks at once; "
                f"a choice needs one place of {v} to branch from"
            )
        choice_places += [x.pid for x in here]
        copied = [_copy(step, event) for step in rest]
        for step in copied:
            for x in segs_of(step):
                places.setdefault(x.pid, x.info)
        changes += changes_of(v, [here, *copied])
    fuse(changes, event, places, transitions, arcs)
    return tuple(dict.fromkeys(choice_places))


def _copy(step: Step, event: str) -> Step:
    def seg(x: Seg) -> Seg:
        return Seg(pid=ids.branched(x.pid, event), info=_retag(x.info, event))

    if isinstance(step, Lanes):
        return Lanes(lanes=tuple(tuple(seg(x) for x in lane) for lane in step.lanes))
    return [seg(x) for x in step]


def _retag(info: PlaceInfo, event: str) -> PlaceInfo:
    if info.kind == "end":
        return info
    return PlaceInfo(
        kind=info.kind,
        agents=info.agents,
        start=info.start,
        end=info.end,
        task=info.task,
        recipe=info.recipe,
        at=info.at,
        path=info.path,
        side=info.side,
        branch=event,
        label=info.label,
    )
