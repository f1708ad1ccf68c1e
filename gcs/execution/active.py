"""The plan being executed, indexed for the controller: which item holds for which transition, where
each vehicle's token is given the item it executes, and the digest of each vehicle's items."""

from __future__ import annotations

import hashlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.fleetplan import FleetPlan
from missions.net.petri import PlanNet, route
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

    @property
    def net(self) -> PlanNet:
        return self.fleet.net

    @property
    def items(self) -> Mapping[str, tuple[MissionItem, ...]]:
        return self.fleet.items

    def hold_at(self, vehicle: str, seq: int | None) -> str | None:
        """The transition whose hold item is `seq` for this vehicle, if any."""
        if seq is None:
            return None
        for t, s in self.holds.get(vehicle, {}).items():
            if s == seq:
                return t
        return None

    def transitions_of(self, vehicle: str) -> tuple[str, ...]:
        return tuple(n for n in self.routes.get(vehicle, ()) if n.startswith("t:"))

    def passed(self, vehicle: str, seq: int) -> tuple[str, ...]:
        """Transitions of the vehicle whose hold lies before item `seq` (they have fired for it)."""
        holds = self.holds.get(vehicle, {})
        return tuple(t for t in self.transitions_of(vehicle) if t in holds and holds[t] < seq)

    def token_places(self, vehicle: str, fired: Sequence[str]) -> frozenset[str]:
        """The places a vehicle's token is in once the given transitions of its route have fired."""
        r = self.routes.get(vehicle, ())
        if not r:
            return frozenset()
        last = [t for t in self.transitions_of(vehicle) if t in fired]
        if not last:
            return frozenset(p for p, cs in self.net.initial.items() if vehicle in cs)
        return frozenset(p for p, cs in self.net.post(last[-1]).items() if vehicle in cs)

    def last_seq(self, vehicle: str) -> int:
        return len(self.items[vehicle]) - 1

    def tasks_in(self, places) -> frozenset[str]:
        return frozenset(t for p in places if (t := self.net.place(p).task))


def activate(fleet: FleetPlan, version: int) -> ActivePlan:
    """Index a prepared plan."""
    holds: dict[str, dict[str, int]] = {}
    for v, items in fleet.items.items():
        holds[v] = {it.ref: it.seq for it in items if it.command == HOLD and it.ref and it.ref.startswith("t:")}
    routes = {v: route(fleet.net, v) for v in fleet.net.colours}
    return ActivePlan(version=version, fleet=fleet, holds=holds, routes=routes,
                      digests={v: digest(items) for v, items in fleet.items.items()})
