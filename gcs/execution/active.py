"""The plan being executed, indexed for the controller: which item holds for which transition, where
each vehicle's token is given the item it executes, and the digest of each vehicle's items."""

from __future__ import annotations

import hashlib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.execution.evidence import photo_tasks
from gcs.fleetplan import FleetPlan
from missions.net import ids
from missions.net.hierarchy import TeamPlan, team_plan
from missions.net.petri import PlanNet, route
from missions.schedule import Schedule, TravelLeg
from vehicles.items import MissionItem

HOLD = mavlink.MAV_CMD_NAV_LOITER_UNLIM


def digest(items: Sequence[MissionItem]) -> str:
    """A hash of a mission as the wire carries it, home (seq 0) left out: ArduPilot rewrites it."""
    h = hashlib.sha256()
    for it in items[1:]:
        x, y = it.wire_xy()
        params = tuple("nan" if p is None else f"{p:.6g}" for p in (it.param1, it.param2, it.param3, it.param4))
        h.update(repr((it.seq, it.frame, it.command, it.autocontinue, params, x, y, f"{it.z:.3f}")).encode())
    return h.hexdigest()[:16]


def first_difference(old: Sequence[MissionItem], new: Sequence[MissionItem]) -> tuple[int, int] | None:
    """The seq range (first, last) where two missions of the same length differ; None if equal."""
    diff = [n.seq for o, n in zip(old, new, strict=True) if n.seq > 0 and digest([o, o]) != digest([n, n])]
    return (diff[0], diff[-1]) if diff else None


@dataclass(frozen=True, kw_only=True)
class ActivePlan:
    """One version of the plan with the indexes execution needs."""

    version: int
    fleet: FleetPlan
    holds: Mapping[str, Mapping[str, int]]  # vehicle -> transition -> seq of its hold item
    routes: Mapping[str, tuple[str, ...]]  # vehicle -> p, t, p, ... (main course)
    digests: Mapping[str, str]
    # task -> vehicle -> camera service, for the tasks done only once the vehicles' photos are reported
    photos: Mapping[str, Mapping[str, str]] = field(default_factory=dict)

    @property
    def net(self) -> PlanNet:
        return self.fleet.net

    @property
    def items(self) -> Mapping[str, tuple[MissionItem, ...]]:
        return self.fleet.items

    @cached_property
    def team(self) -> TeamPlan:
        """The hierarchical team plan of this version (built on first use)."""
        return team_plan(self.net)

    def vehicles_of(self, who: str | Iterable[str] | None) -> list[str]:
        """A vehicle, a subteam of the team plan (A, AA, …), a list of either, or None for all."""
        vehicles = self.fleet.mission.vehicles
        if who is None:
            return sorted(vehicles)
        out: list[str] = []
        for n in [who] if isinstance(who, str) else list(who):
            if n in vehicles:
                out.append(n)
            elif n in self.team.subteams:
                out += sorted(self.team.subteams[n])
            else:
                raise KeyError(f"no vehicle or subteam {n!r}")
        return sorted(dict.fromkeys(out))

    def hold_at(self, vehicle: str, seq: int | None) -> str | None:
        """The transition whose hold item is `seq` for this vehicle, if any."""
        if seq is None:
            return None
        for t, s in self.holds.get(vehicle, {}).items():
            if s == seq:
                return t
        return None

    def transitions_of(self, vehicle: str) -> tuple[str, ...]:
        return tuple(n for n in self.routes.get(vehicle, ()) if ids.is_transition(n))

    def passed(self, vehicle: str, seq: int) -> tuple[str, ...]:
        """Transitions of the vehicle whose hold lies before item `seq` (they have fired for it)."""
        holds = self.holds.get(vehicle, {})
        return tuple(t for t in self.transitions_of(vehicle) if t in holds and holds[t] < seq)

    def token_places(self, vehicle: str, fired: Sequence[str]) -> frozenset[str]:
        """The places a vehicle's token is in once the given transitions of its route have fired."""
        r = self.routes.get(vehicle, ())
        if not r:
            return frozenset()
        course = self.transitions_of(vehicle)
        last = max((i for i, t in enumerate(course) if t in fired), default=-1)
        # the route up to its last fired transition, as if every one before it had fired too
        here = {p for p, cs in self.net.initial.items() if vehicle in cs}
        for t in course[: last + 1]:
            here -= {p for p, cs in self.net.pre(t).items() if vehicle in cs}
            here |= {p for p, cs in self.net.post(t).items() if vehicle in cs}
        return frozenset(here)

    def last_seq(self, vehicle: str) -> int:
        return len(self.items[vehicle]) - 1

    def tasks_in(self, places) -> frozenset[str]:
        return frozenset(t for p in places if (t := self.net.place(p).task))


def activate(fleet: FleetPlan, version: int) -> ActivePlan:
    """Index a prepared plan."""
    holds: dict[str, dict[str, int]] = {}
    for v, items in fleet.items.items():
        holds[v] = {it.ref: it.seq for it in items if it.command == HOLD and it.ref and ids.is_transition(it.ref)}
    routes = {v: route(fleet.net, v) for v in fleet.net.colours}
    return ActivePlan(
        version=version,
        fleet=fleet,
        holds=holds,
        routes=routes,
        digests={v: digest(items) for v, items in fleet.items.items()},
        photos=photo_tasks(fleet),
    )


def without_waypoints_of_the_moment(schedule: Schedule) -> Schedule:
    """The schedule with the repair's temporary points (`@vehicle:time`, where a vehicle was when the
    repair began) taken out of the middle of its travel paths.

    Such a point lies on the vehicle's route; flying or driving through it would only turn the vehicle
    back to where it was when the repair started. The dispatch starts from where the vehicle is instead,
    and a vehicle whose route did not change keeps items equal to those on board.
    """

    def inner(path: tuple[str, ...]) -> tuple[str, ...]:
        if len(path) <= 2:
            return path
        return (path[0], *(p for p in path[1:-1] if not ids.is_here(p)), path[-1])

    legs: list[TravelLeg] = []
    for leg in sorted(schedule.travel, key=lambda leg: (leg.agent, leg.start)):
        prev = legs[-1] if legs else None
        if prev is not None and prev.agent == leg.agent and ids.is_here(prev.to) and leg.origin == prev.to:
            legs[-1] = TravelLeg(
                agent=leg.agent,
                origin=prev.origin,
                to=leg.to,
                start=prev.start,
                end=leg.end,
                path=inner((*prev.path, *leg.path[1:])),
            )
        else:
            legs.append(
                TravelLeg(
                    agent=leg.agent, origin=leg.origin, to=leg.to, start=leg.start, end=leg.end, path=inner(leg.path)
                )
            )
    return Schedule(
        mission=schedule.mission,
        status=schedule.status,
        objective=schedule.objective,
        makespan=schedule.makespan,
        solve_seconds=schedule.solve_seconds,
        tasks=schedule.tasks,
        dropped=schedule.dropped,
        travel=tuple(legs),
        stats=schedule.stats,
    )
