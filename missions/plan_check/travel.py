"""The travel a plan gives each vehicle: the moves its located tasks need, time between them, and each leg's
path (points, fence, open roads) and times."""

from __future__ import annotations

from collections.abc import Sequence
from itertools import pairwise

from missions.errors import Problem
from missions.fence import LocalZone, fence_path, leg_problem, local_zones
from missions.model import Mission, Vehicle
from missions.plan_check.words import EPS, TRAVEL_EPS, near, num
from missions.schedule import ScheduledTask, TravelLeg
from missions.travel import TravelModel


def check_travel(
    mission: Mission,
    v: Vehicle,
    mine: Sequence[ScheduledTask],
    legs: Sequence[tuple[int, TravelLeg]],
    where: dict[str, str],
    travel: TravelModel,
) -> list[Problem]:
    """A vehicle's legs against the moves its located tasks need, in time order from its start."""
    bad: list[Problem] = []
    points = mission.map.points
    located = [st for st in mine if st.at is not None and st.at in points]
    # the moves its located tasks need, in time order: from its start to each new point
    needed: list[tuple[str, str, float, ScheduledTask]] = []  # (from, to, free from, the task at `to`)
    here, free = v.start, 0.0
    for st in located:
        assert st.at is not None  # located is filtered on tasks with a point
        if st.at != here:
            needed.append((here, st.at, free, st))
            here, free = st.at, st.end
        else:
            free = max(free, st.end)
    bad += _pair_times(v, located, where, travel)
    have = [(leg.origin, leg.to) for _, leg in legs]
    want = [(a, b) for a, b, _, _ in needed]
    if have != want:
        chain = "; ".join(f"{a}->{b}" for a, b in want) or "none"
        plan = "; ".join(f"{a}->{b}" for a, b in have) or "none"
        at = f"travel[{legs[0][0]}]" if legs else "travel"
        bad.append(
            Problem(
                path=at, message=f"{v.name} moves {plan} in the plan; from its start {v.start} its tasks need {chain}"
            )
        )
        return bad
    closed = {frozenset(x) for x in mission.map.blocked}
    roads = {frozenset((r.a, r.b)) for r in mission.map.roads} - closed
    zones = local_zones(mission.origin, mission.fence_of(v.name), fence_path(v))
    for (k, leg), (_, _, free, st) in zip(legs, needed, strict=True):
        bad += _leg(mission, v, k, leg, free, st, zones, roads, closed, travel)
    return bad


def _pair_times(
    v: Vehicle, located: Sequence[ScheduledTask], where: dict[str, str], travel: TravelModel
) -> list[Problem]:
    """Each two located tasks of the vehicle at different points: a way between them, and time to take it."""
    bad: list[Problem] = []
    for i, a in enumerate(located):
        for b in located[i + 1 :]:
            if a.at == b.at:
                continue
            assert a.at is not None and b.at is not None  # located tasks have a point
            tt = travel.open_seconds(v, a.at, b.at)
            if tt is None:
                bad.append(
                    Problem(
                        path=where[b.task],
                        message=f"{v.name} cannot get from {a.at} to {b.at} for {b.task}: no open road",
                    )
                )
            elif b.start < a.end + tt - TRAVEL_EPS:
                bad.append(
                    Problem(
                        path=where[b.task],
                        message=f"{v.name}: {a.task} at {a.at} ends at {num(a.end)} s, "
                        f"{b.task} at {b.at} starts at {num(b.start)} s; the "
                        f"way takes {tt:.1f} s",
                    )
                )
    return bad


def _leg(
    mission: Mission,
    v: Vehicle,
    k: int,
    leg: TravelLeg,
    free: float,
    st: ScheduledTask,
    zones: Sequence[LocalZone],
    roads: set[frozenset[str]],
    closed: set[frozenset[str]],
    travel: TravelModel,
) -> list[Problem]:
    """One leg of the plan against the move it stands for: its path, the fence, the roads, its times."""
    bad: list[Problem] = []
    points = mission.map.points
    at = f"travel[{k}]"
    path = leg.path
    if not path or path[0] != leg.origin or path[-1] != leg.to:
        bad.append(Problem(path=f"{at}.path", message=f"{v.name}: the path does not join {leg.origin} to {leg.to}"))
        return bad
    unknown = [p for p in path if p not in points]
    if unknown:
        bad.append(
            Problem(
                path=f"{at}.path",
                message=f"{v.name}: no point {unknown[0]!r} in the file's map{near(unknown[0], points)}",
            )
        )
        return bad
    fenced = [(a, b, why) for a, b in pairwise(path) if (why := leg_problem(zones, points[a], points[b]))]
    if fenced:
        a, b, why = fenced[0]
        bad.append(Problem(path=f"{at}.path", message=f"{v.name}: the leg {a}-{b} {why}"))
        return bad
    if v.kind == "rover":
        shut = [(a, b) for a, b in pairwise(path) if frozenset((a, b)) not in roads]
        if shut:
            a, b = shut[0]
            why = "blocked" if frozenset((a, b)) in closed else "not a road"
            bad.append(Problem(path=f"{at}.path", message=f"{v.name} drives {a}-{b}, {why} in the file"))
            return bad
    secs = travel.path_metres(v, path) / v.speed
    if leg.end - leg.start < secs - TRAVEL_EPS:
        bad.append(
            Problem(
                path=at,
                message=f"{v.name}: {' -> '.join(path)} takes {secs:.3f} s at "
                f"{num(v.speed)} m/s; the plan allows {num(leg.end - leg.start)} s",
            )
        )
    if leg.start < free - EPS:
        bad.append(
            Problem(
                path=f"{at}.start",
                message=f"{v.name} leaves {leg.origin} at {num(leg.start)} s, "
                f"before its work there ends at {num(free)} s",
            )
        )
    if leg.end > st.start + TRAVEL_EPS:
        bad.append(
            Problem(
                path=f"{at}.end",
                message=f"{v.name} reaches {leg.to} at {num(leg.end)} s, after "
                f"{st.task} starts there at {num(st.start)} s",
            )
        )
    return bad
