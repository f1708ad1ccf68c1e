"""Schedule → PlanNet: recipe executions and per-vehicle transits as places, fused synchronisation points
as transitions, one coloured token per vehicle.

Each vehicle's token goes from its start place through transits and tasks to its end place (ids: `ids.py`). A transition groups every
vehicle change that happens together: the vehicles leaving a task at its end and those joining the
next task at its start are one synchronisation point when the schedule makes them coincide. A vehicle
doing several tasks at once keeps its token in one of them and is a *side* participant of the others;
when each of those tasks needs its token, it forks into lanes, one per task at a time, and joins again.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass

import networkx as nx

from missions.errors import NetError
from missions.model import Mission
from missions.net import ids
from missions.net.petri import PlaceInfo, PlanNet, TransitionInfo, make_net
from missions.schedule import Schedule, ScheduledTask

EPS = 1e-6


@dataclass(frozen=True, kw_only=True)
class _Seg:
    """One stretch of a vehicle's timeline: the place its token sits in."""

    pid: str
    info: PlaceInfo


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
    primary = _primaries(schedule)
    main = {v: _timeline(schedule, v, primary, mission, branch=None) for v in vehicles}
    places: dict[str, PlaceInfo] = {}
    for steps in main.values():
        for step in steps:
            for s in _segs(step):
                places[s.pid] = s.info
    changes = [ch for v, steps in main.items() for ch in _changes(v, steps)]
    transitions: dict[str, TransitionInfo] = {}
    arcs: list[tuple[str, str, frozenset[str]]] = []
    _fuse(changes, None, places, transitions, arcs)
    choices: dict[str, tuple[str, ...]] = {}
    for event, alt in (branches or {}).items():
        choices[event] = _add_branch(event, alt, schedule, mission, vehicles, main, places, transitions, arcs)
    initial = {main[v][0][0].pid: frozenset({v}) for v in vehicles}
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


def _primaries(schedule: Schedule) -> dict[str, frozenset[str]]:
    """task -> vehicles whose token goes into it.

    A vehicle's token steps through its tasks in time order; tasks it does over the very same span
    form a bundle its token forks into and joins from; a task overlapping otherwise gets it as a
    side participant.
    """
    order = sorted(schedule.tasks, key=lambda t: (t.start, t.end, -len(t.agents), t.task))
    by_vehicle: dict[str, list[ScheduledTask]] = {}
    for t in order:
        for v in t.agents:
            mine = by_vehicle.setdefault(v, [])
            if not mine or t.start >= mine[-1].end - EPS or _same_span(t, mine[-1]):
                mine.append(t)
    prim = {t.task: {v for v, ts in by_vehicle.items() if t in ts} for t in schedule.tasks}
    # a task all of whose vehicles were busy elsewhere: one of them moves its token here instead,
    # provided the tasks it leaves keep a token of someone else
    for t in order:
        if prim[t.task]:
            continue
        for v in sorted(t.agents):
            clash = [u for u in by_vehicle.get(v, []) if u.start < t.end - EPS and t.start < u.end - EPS]
            if all(len(prim[u.task]) > 1 for u in clash):
                for u in clash:
                    prim[u.task].discard(v)
                    by_vehicle[v].remove(u)
                by_vehicle[v].append(t)
                prim[t.task].add(v)
                break
        else:
            # every vehicle of it holds the only token of a task it overlaps: the first one forks its
            # token, one lane per task at once (_lanes)
            v = min(t.agents)
            by_vehicle[v].append(t)
            prim[t.task].add(v)
    return {k: frozenset(v) for k, v in prim.items()}


def _same_span(a: ScheduledTask, b: ScheduledTask) -> bool:
    return abs(a.start - b.start) < EPS and abs(a.end - b.end) < EPS and (a.at == b.at or None in (a.at, b.at))


@dataclass(frozen=True, kw_only=True)
class Lanes:
    """A vehicle's token forked over tasks it does at once with different spans: places per lane, in time order."""

    lanes: tuple[tuple[_Seg, ...], ...]


# the places a vehicle's token is in at once: one, a bundle of same-span tasks, or lanes
Step = list[_Seg] | Lanes


def _timeline(
    schedule: Schedule, v: str, primary: Mapping[str, frozenset[str]], mission: Mission | None, *, branch: str | None
) -> list[Step]:
    """The places of vehicle v's token in time order, gap-free from its start to its end."""
    tasks = sorted((t for t in schedule.tasks if v in primary.get(t.task, ())), key=lambda t: (t.start, t.end, t.task))
    bundles: list[list[ScheduledTask]] = []
    for t in tasks:
        if bundles and (_same_span(t, bundles[-1][0]) or t.start < max(u.end for u in bundles[-1]) - EPS):
            bundles[-1].append(t)
        else:
            bundles.append([t])
    legs = sorted((leg for leg in schedule.travel if leg.agent == v), key=lambda leg: leg.start)
    where = mission.vehicles[v].start if mission is not None and v in mission.vehicles else None
    steps: list[Step] = []
    k = lanes = 0
    first = bundles[0][0] if bundles else None
    first_leg = next((leg for leg in legs if first is None or leg.end <= first.start + EPS), None)
    depart = first_leg.start if first_leg else (first.start if first else 0.0)
    steps.append(
        [
            _Seg(
                pid=ids.start(v),
                info=PlaceInfo(
                    kind="start", agents=frozenset({v}), start=0.0, end=depart, at=where, label=f"{v} at start"
                ),
            )
        ]
    )
    cursor = depart
    for bundle in bundles:
        t0 = bundle[0]
        gap = [leg for leg in legs if leg.start >= cursor - EPS and leg.end <= t0.start + EPS]
        if gap or t0.start > cursor + EPS:
            k += 1
            path = _join_paths(gap)
            to = t0.at or (path[-1] if path else where)
            steps.append(
                [
                    _Seg(
                        pid=ids.transit(v, k, branch),
                        info=PlaceInfo(
                            kind="transit",
                            agents=frozenset({v}),
                            start=cursor,
                            end=t0.start,
                            at=to,
                            path=path,
                            branch=branch,
                            label=f"{v} → {to}" if path else f"{v} waits at {to or 'its place'}",
                        ),
                    )
                ]
            )
        cursor = max([cursor, *(t.end for t in bundle)])
        where = t0.at or where
        segs = {
            t.task: _Seg(
                pid=ids.place(t.task, branch),
                info=PlaceInfo(
                    kind="task",
                    agents=frozenset(t.agents),
                    side=frozenset(t.agents) - primary[t.task],
                    start=t.start,
                    end=t.end,
                    task=t.task,
                    recipe=t.recipe,
                    at=t.at,
                    branch=branch,
                    label=f"{t.task} ({t.recipe})",
                ),
            )
            for t in bundle
        }
        if all(_same_span(t, t0) for t in bundle):
            steps.append(list(segs.values()))
        else:
            lanes += 1
            steps.append(_lanes(v, bundle, segs, where, lanes, branch))
    tail = [leg for leg in legs if leg.start >= cursor - EPS]
    path = _join_paths(tail)
    if path:
        where = path[-1]
    end = max([schedule.makespan, cursor, *(leg.end for leg in tail)])
    steps.append(
        [
            _Seg(
                pid=ids.end(v),
                info=PlaceInfo(
                    kind="end", agents=frozenset({v}), start=cursor, end=end, at=where, path=path, label=f"{v} done"
                ),
            )
        ]
    )
    return steps


def _lanes(
    v: str, bundle: list[ScheduledTask], segs: Mapping[str, _Seg], at: str | None, lane_no: int, branch: str | None
) -> Lanes:
    """Tasks a vehicle does at once over partly overlapping spans: its token forks at the first start
    into one lane per task it does at a time, each lane waiting for its tasks, and joins at the last end."""
    start, end = min(t.start for t in bundle), max(t.end for t in bundle)
    tracks: list[list[ScheduledTask]] = []
    for t in sorted(bundle, key=lambda t: (t.start, t.end, t.task)):
        free = next((tr for tr in tracks if tr[-1].end <= t.start + EPS), None)
        if free is None:
            tracks.append([t])
        else:
            free.append(t)
    out: list[tuple[_Seg, ...]] = []
    n = 0

    def wait(a: float, b: float) -> _Seg:
        nonlocal n
        n += 1
        return _Seg(
            pid=ids.lane(v, lane_no, n, branch),
            info=PlaceInfo(
                kind="transit",
                agents=frozenset({v}),
                start=a,
                end=b,
                at=at,
                branch=branch,
                label=f"{v} waits at {at or 'its place'}",
            ),
        )

    for track in tracks:
        lane: list[_Seg] = []
        cursor = start
        for t in track:
            if t.start > cursor + EPS:
                lane.append(wait(cursor, t.start))
            lane.append(segs[t.task])
            cursor = t.end
        if cursor < end - EPS:
            lane.append(wait(cursor, end))
        out.append(tuple(lane))
    return Lanes(lanes=tuple(out))


def _segs(step: Step) -> list[_Seg]:
    return [x for lane in step.lanes for x in lane] if isinstance(step, Lanes) else step


def _entry(step: Step) -> list[_Seg]:
    return [lane[0] for lane in step.lanes] if isinstance(step, Lanes) else step


def _exit(step: Step) -> list[_Seg]:
    return [lane[-1] for lane in step.lanes] if isinstance(step, Lanes) else step


def _changes(v: str, steps: list[Step]) -> list[Change]:
    """The vehicle's token moves along its steps: whole steps, and within each lane of a fork."""
    out: list[Change] = []
    for a, b in itertools.pairwise(steps):
        out.append((v, _exit(a), _entry(b)))
        if isinstance(b, Lanes):
            out += [(v, [x], [y]) for lane in b.lanes for x, y in itertools.pairwise(lane)]
    return out


def _join_paths(legs) -> tuple[str, ...]:
    path: list[str] = []
    for leg in legs:
        pts = list(leg.path) or [leg.origin, leg.to]
        path += pts[1:] if path and path[-1] == pts[0] else pts
    return tuple(path)


class _Union:
    def __init__(self) -> None:
        self.parent: dict[tuple, tuple] = {}

    def find(self, x: tuple) -> tuple:
        self.parent.setdefault(x, x)
        while self.parent[x] != x:
            self.parent[x] = self.parent[self.parent[x]]
            x = self.parent[x]
        return x

    def union(self, a: tuple, b: tuple) -> None:
        self.parent[self.find(a)] = self.find(b)


Change = tuple[str, Step, Step]  # vehicle v leaves the places of one step for those of the next


def _fuse(
    changes: list[Change],
    branch: str | None,
    places: dict[str, PlaceInfo],
    transitions: dict[str, TransitionInfo],
    arcs: list[tuple[str, str, frozenset[str]]],
) -> None:
    """Group vehicle changes into synchronisation transitions: those sharing a task's start or end."""
    changes = list(changes)
    waits = 0
    while True:
        groups = _group(changes, branch)
        looped = _cycle(groups)
        if not looped:
            break
        # zero-length activities fused a start with a later end: the vehicles going around them
        # wait a moment in a place of their own, so that the transitions follow one another
        before = waits
        for key in looped["groups"]:
            for ch in list(groups[key]):
                v, a, b = ch
                if not ({x.pid for x in a} | {x.pid for x in b}) & looped["places"]:
                    waits += 1
                    at = _step_end(a)
                    w = [
                        _Seg(
                            pid=ids.wait(v, waits, branch),
                            info=PlaceInfo(
                                kind="transit",
                                agents=frozenset({v}),
                                start=at,
                                end=at,
                                at=a[0].info.at,
                                branch=branch,
                                label=f"{v} waits",
                            ),
                        )
                    ]
                    places[w[0].pid] = w[0].info
                    i = changes.index(ch)
                    changes[i : i + 1] = [(v, a, w), (v, w, b)]
        if waits == before:
            raise NetError(f"cannot order the zero-length activities {sorted(looped['places'])} into transitions")

    def when(g: list[Change]) -> float:
        return max(s.info.end for _, a, _ in g for s in a)

    ordered = sorted(groups.values(), key=lambda g: (when(g), sorted(s.pid for _, a, _ in g for s in a)))
    n = len(transitions)
    for group in ordered:
        n += 1
        tid = ids.transition(n)
        ins: dict[str, set[str]] = {}
        outs: dict[str, set[str]] = {}
        for v, a, b in group:
            for s in a:
                ins.setdefault(s.pid, set()).add(v)
            for s in b:
                outs.setdefault(s.pid, set()).add(v)
        transitions[tid] = TransitionInfo(agents=frozenset(v for v, _, _ in group), time=when(group), branch=branch)
        arcs += [(p, tid, frozenset(cs)) for p, cs in sorted(ins.items())]
        arcs += [(tid, p, frozenset(cs)) for p, cs in sorted(outs.items())]


def _group(changes: list[Change], branch: str | None) -> dict[tuple, list[Change]]:
    uf = _Union()
    for _v, a, b in changes:
        keys = [("end", s.pid, branch) for s in a] + [("start", s.pid, branch) for s in b]
        for key in keys[1:]:
            uf.union(keys[0], key)
    groups: dict[tuple, list[Change]] = {}
    for ch in changes:
        groups.setdefault(uf.find(("end", ch[1][0].pid, branch)), []).append(ch)
    return groups


def _cycle(groups: dict[tuple, list[Change]]) -> dict | None:
    """A cycle among the would-be transitions (zero-length places between them): its groups and places."""
    g = nx.DiGraph()
    takes: dict[str, list[tuple]] = {}
    for key, group in groups.items():
        g.add_node(key)
        for _, a, _ in group:
            for x in a:
                takes.setdefault(x.pid, []).append(key)
    for key, group in groups.items():
        for _, _, b in group:
            for x in b:
                for k2 in takes.get(x.pid, ()):
                    g.add_edge(key, k2, place=x.pid)
    try:
        cycle = nx.find_cycle(g)
    except nx.NetworkXNoCycle:
        return None
    return {
        "groups": list(dict.fromkeys(k for edge in cycle for k in edge[:2])),
        "places": {g.edges[u, v]["place"] for u, v, *_ in cycle},
    }


def _same(a: Step, b: Step) -> bool:
    if isinstance(a, Lanes) or isinstance(b, Lanes):
        return (
            isinstance(a, Lanes)
            and isinstance(b, Lanes)
            and len(a.lanes) == len(b.lanes)
            and all(
                len(x) == len(y) and all(_same([p], [q]) for p, q in zip(x, y, strict=True))
                for x, y in zip(a.lanes, b.lanes, strict=True)
            )
        )
    if len(a) != len(b):
        return False
    for x, y in zip(sorted(a, key=lambda s: s.pid), sorted(b, key=lambda s: s.pid), strict=True):
        p, q = x.info, y.info
        # an end place lasts until the makespan, which the other course may move: not a difference
        same_end = abs(p.end - q.end) < EPS or p.kind == q.kind == "end"
        if not (
            x.pid == y.pid
            and abs(p.start - q.start) < EPS
            and same_end
            and p.agents == q.agents
            and p.recipe == q.recipe
        ):
            return False
    return True


def _step_end(s: Step) -> float:
    return max(x.info.end for x in _segs(s))


def _step_start(s: Step) -> float:
    return min(x.info.start for x in _segs(s))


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
    alt_primary = _primaries(alt)
    alt_main = {v: _timeline(alt, v, alt_primary, mission, branch=None) for v in vehicles}

    def diverges(v: str) -> bool:
        m, a = main[v], alt_main[v]
        return len(m) != len(a) or not all(_same(x, y) for x, y in zip(m, a, strict=True))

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
        j = next((i for i, step in enumerate(m) if _step_end(step) >= tau - EPS), len(m) - 1)
        for i in range(j):
            if i >= len(a) or not _same(m[i], a[i]):
                raise NetError(
                    f"event {event}: the alternative does not share {v}'s executed prefix "
                    f"({_segs(m[i])[0].pid}, done by {_step_end(m[i]):g}, differs)"
                )
        if (
            j >= len(a)
            or [x.pid for x in _segs(m[j])] != [x.pid for x in _segs(a[j])]
            or abs(_step_start(m[j]) - _step_start(a[j])) > EPS
        ):
            raise NetError(
                f"event {event}: the alternative does not share {v}'s executed prefix "
                f"(it changes {_segs(m[j])[0].pid}, begun at {_step_start(m[j]):g} before the event)"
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
            for x in _segs(step):
                places.setdefault(x.pid, x.info)
        changes += _changes(v, [here, *copied])
    _fuse(changes, event, places, transitions, arcs)
    return tuple(dict.fromkeys(choice_places))


def _copy(step: Step, event: str) -> Step:
    def seg(x: _Seg) -> _Seg:
        return _Seg(pid=ids.branched(x.pid, event), info=_retag(x.info, event))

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
