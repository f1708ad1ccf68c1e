"""A vehicle's timeline in the plan net: the places its token is in, in time order (steps: one place, a bundle of
same-span tasks, or lanes of tasks it does at once over partly overlapping spans)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from missions.model import Mission
from missions.net import ids
from missions.net.petri import PlaceInfo
from missions.schedule import Schedule, ScheduledTask

EPS = 1e-6


@dataclass(frozen=True, kw_only=True)
class Seg:
    """One stretch of a vehicle's timeline: the place its token sits in."""

    pid: str
    info: PlaceInfo


def primaries(schedule: Schedule) -> dict[str, frozenset[str]]:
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
            if not mine or t.start >= mine[-1].end - EPS or same_span(t, mine[-1]):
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


def same_span(a: ScheduledTask, b: ScheduledTask) -> bool:
    return abs(a.start - b.start) < EPS and abs(a.end - b.end) < EPS and (a.at == b.at or None in (a.at, b.at))


@dataclass(frozen=True, kw_only=True)
class Lanes:
    """A vehicle's token forked over tasks it does at once with different spans: places per lane, in time order."""

    lanes: tuple[tuple[Seg, ...], ...]


Step = list[Seg] | Lanes


def timeline(
    schedule: Schedule, v: str, primary: Mapping[str, frozenset[str]], mission: Mission | None, *, branch: str | None
) -> list[Step]:
    """The places of vehicle v's token in time order, gap-free from its start to its end."""
    tasks = sorted((t for t in schedule.tasks if v in primary.get(t.task, ())), key=lambda t: (t.start, t.end, t.task))
    bundles = _bundles(tasks)
    legs = sorted((leg for leg in schedule.travel if leg.agent == v), key=lambda leg: leg.start)
    where = mission.vehicles[v].start if mission is not None and v in mission.vehicles else None
    steps: list[Step] = []
    k = lanes = 0
    first = bundles[0][0] if bundles else None
    first_leg = next((leg for leg in legs if first is None or leg.end <= first.start + EPS), None)
    depart = first_leg.start if first_leg else (first.start if first else 0.0)
    steps.append(
        [
            Seg(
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
            path = join_paths(gap)
            to = t0.at or (path[-1] if path else where)
            steps.append([_transit(v, k, cursor, t0.start, path, to, branch)])
        cursor = max([cursor, *(t.end for t in bundle)])
        where = t0.at or where
        segs = {t.task: _task_seg(t, primary, branch) for t in bundle}
        if all(same_span(t, t0) for t in bundle):
            steps.append(list(segs.values()))
        else:
            lanes += 1
            steps.append(_lanes(v, bundle, segs, where, lanes, branch))
    tail = [leg for leg in legs if leg.start >= cursor - EPS]
    path = join_paths(tail)
    if path:
        where = path[-1]
    end = max([schedule.makespan, cursor, *(leg.end for leg in tail)])
    steps.append(
        [
            Seg(
                pid=ids.end(v),
                info=PlaceInfo(
                    kind="end", agents=frozenset({v}), start=cursor, end=end, at=where, path=path, label=f"{v} done"
                ),
            )
        ]
    )
    return steps


def _bundles(tasks: list[ScheduledTask]) -> list[list[ScheduledTask]]:
    """Tasks in start order grouped where they overlap: each group is one step of the token."""
    bundles: list[list[ScheduledTask]] = []
    for t in tasks:
        if bundles and (same_span(t, bundles[-1][0]) or t.start < max(u.end for u in bundles[-1]) - EPS):
            bundles[-1].append(t)
        else:
            bundles.append([t])
    return bundles


def _transit(
    v: str, k: int, start: float, end: float, path: tuple[str, ...], to: str | None, branch: str | None
) -> Seg:
    """The k-th place of v between tasks: travelling along `path`, or waiting."""
    return Seg(
        pid=ids.transit(v, k, branch),
        info=PlaceInfo(
            kind="transit",
            agents=frozenset({v}),
            start=start,
            end=end,
            at=to,
            path=path,
            branch=branch,
            label=f"{v} → {to}" if path else f"{v} waits at {to or 'its place'}",
        ),
    )


def _task_seg(t: ScheduledTask, primary: Mapping[str, frozenset[str]], branch: str | None) -> Seg:
    """The place where a task is done; its vehicles but the primary ones are side participants."""
    return Seg(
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


def _lanes(
    v: str, bundle: list[ScheduledTask], segs: Mapping[str, Seg], at: str | None, lane_no: int, branch: str | None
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
    out: list[tuple[Seg, ...]] = []
    n = 0

    def wait(a: float, b: float) -> Seg:
        nonlocal n
        n += 1
        return Seg(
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
        lane: list[Seg] = []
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


def segs_of(step: Step) -> list[Seg]:
    return [x for lane in step.lanes for x in lane] if isinstance(step, Lanes) else step


def entry_of(step: Step) -> list[Seg]:
    return [lane[0] for lane in step.lanes] if isinstance(step, Lanes) else step


def exit_of(step: Step) -> list[Seg]:
    return [lane[-1] for lane in step.lanes] if isinstance(step, Lanes) else step


def join_paths(legs) -> tuple[str, ...]:
    path: list[str] = []
    for leg in legs:
        pts = list(leg.path) or [leg.origin, leg.to]
        path += pts[1:] if path and path[-1] == pts[0] else pts
    return tuple(path)


def same_step(a: Step, b: Step) -> bool:
    if isinstance(a, Lanes) or isinstance(b, Lanes):
        return (
            isinstance(a, Lanes)
            and isinstance(b, Lanes)
            and len(a.lanes) == len(b.lanes)
            and all(
                len(x) == len(y) and all(same_step([p], [q]) for p, q in zip(x, y, strict=True))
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


def step_end(s: Step) -> float:
    return max(x.info.end for x in segs_of(s))


def step_start(s: Step) -> float:
    return min(x.info.start for x in segs_of(s))
