"""Travel times and paths: copters fly straight lines, rovers drive the shortest open road path; both keep
to their geofence (a copter routes around a zone through the map's points, a rover's road that crosses
one is closed for it)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from itertools import pairwise
from typing import Protocol, cast

import networkx as nx

from missions.fence import LocalZone, fence_path, leg_problem, local_zones, point_problem
from missions.model import FenceZone, Mission, Vehicle

ROUTE_POINTS = 300  # map points beyond which a copter blocked by its fence is not routed around (n² legs)


def _shortest_from(g: nx.Graph[str], a: str) -> tuple[dict[str, float], dict[str, list[str]]]:
    """Dijkstra's lengths and paths from a (cast: the stub does not overload on a missing target)."""
    return cast(tuple[dict[str, float], dict[str, list[str]]], nx.single_source_dijkstra(g, a, weight="length"))


@dataclass(frozen=True)
class Route:
    path: tuple[str, ...]
    length: float  # metres


class TravelModel:
    """Answers 'how long and which way' for a vehicle between two named points.

    Distances are worked out once and only where asked: the road graph holds only the points roads
    touch, and the shortest roads from a point are searched the first time a rover leaves it (then
    kept, with their paths). A 400,000-point map whose tasks use a few points costs a few searches,
    not 400,000 (all pairs took minutes, and memory by the gigabyte).
    """

    def __init__(self, mission: Mission) -> None:
        self.mission = mission
        self._from: dict[str, tuple[dict[str, float], dict[str, list[str]]]] = {}
        # per geofence (vehicles may have their own): its zones in metres, its graphs and searches
        self._zones: dict[tuple[FenceZone, ...], tuple[LocalZone, ...]] = {}
        self._fenced: dict[tuple[tuple[FenceZone, ...], str, str], tuple[dict[str, float], dict[str, list[str]]]] = {}
        self._graphs: dict[tuple[tuple[FenceZone, ...], str], nx.Graph[str]] = {}
        self._flight, self._drive = _Flight(self), _Drive(self)

    def _way(self, vehicle: Vehicle) -> _Way:
        """How this vehicle's kind travels: the one place a copter and a rover differ here."""
        return self._flight if vehicle.kind == "copter" else self._drive

    def fence(self, vehicle: Vehicle) -> tuple[FenceZone, ...]:
        """The zones that bind the vehicle: its own geofence, else the mission's."""
        return self.mission.geofence if vehicle.geofence is None else vehicle.geofence

    def zones(self, vehicle: Vehicle) -> tuple[LocalZone, ...]:
        """The vehicle's geofence in metres, labelled with its key path in the file."""
        fence = self.fence(vehicle)
        if fence not in self._zones:
            self._zones[fence] = local_zones(self.mission.origin, fence, fence_path(vehicle))
        return self._zones[fence]

    def _fenced_graph(self, vehicle: Vehicle) -> nx.Graph[str]:
        """The legs this vehicle's fence allows: a rover's open roads, a copter's straight lines between
        map points (none past ROUTE_POINTS points: then only direct legs are flown)."""
        fence = self.fence(vehicle)
        key = (fence, vehicle.kind)
        if key not in self._graphs:
            self._graphs[key] = self._way(vehicle).fenced_graph(self.zones(vehicle))
        return self._graphs[key]

    def _fenced_from(self, vehicle: Vehicle, a: str) -> tuple[dict[str, float], dict[str, list[str]]]:
        key = (self.fence(vehicle), vehicle.kind, a)
        if key not in self._fenced:
            g = self._fenced_graph(vehicle)
            self._fenced[key] = _shortest_from(g, a) if a in g else ({a: 0.0}, {a: [a]})
        return self._fenced[key]

    def _ways(self, vehicle: Vehicle, a: str, b: str) -> tuple[dict[str, float], dict[str, list[str]]] | None:
        """Lengths and paths from a when the vehicle's fence matters for a→b; None when it does not."""
        if not self.fence(vehicle) or not self._way(vehicle).fence_matters(vehicle, a, b):
            return None
        return self._fenced_from(vehicle, a)

    def blocked(self, vehicle: Vehicle, a: str | None, b: str) -> str | None:
        """Why the fence keeps this vehicle from getting from a to b (for the infeasibility report), or None."""
        if a is None or not self.fence(vehicle) or self.seconds(vehicle, a, b) is not None:
            return None
        zones, pts = self.zones(vehicle), self.mission.map.points
        for name in (b, a):
            why = point_problem(zones, pts[name])
            if why is not None:
                return f"{name} is {why}"
        return self._way(vehicle).cut_off(zones, a, b)

    @cached_property
    def roads(self) -> nx.Graph[str]:
        """The undirected road graph without blocked roads, weighted by length (road points only)."""
        m = self.mission.map
        closed = {frozenset(b) for b in m.blocked}
        g: nx.Graph[str] = nx.Graph()
        for r in m.roads:
            if frozenset((r.a, r.b)) in closed:
                continue
            length = r.length if r.length is not None else m.distance(r.a, r.b)
            if not g.has_edge(r.a, r.b) or g[r.a][r.b]["length"] > length:
                g.add_edge(r.a, r.b, length=length)
        return g

    def roads_from(self, a: str) -> tuple[dict[str, float], dict[str, list[str]]]:
        """Shortest road lengths and paths from `a` to every point it reaches (searched once)."""
        if a not in self._from:
            if a in self.roads:
                self._from[a] = _shortest_from(self.roads, a)
            else:
                self._from[a] = ({a: 0.0}, {a: [a]})
        return self._from[a]

    def route(self, vehicle: Vehicle, a: str, b: str) -> Route | None:
        """The way from a to b for this vehicle, or None when it cannot get there."""
        if a == b:
            return Route(path=(a,), length=0.0)
        ways = self._ways(vehicle, a, b)
        if ways is not None:
            lengths, paths = ways
            return Route(path=tuple(paths[b]), length=lengths[b]) if b in lengths else None
        return self.open_route(vehicle, a, b)

    def open_route(self, vehicle: Vehicle, a: str, b: str) -> Route | None:
        """The way from a to b with no fence: a copter's straight line, a rover's shortest open roads."""
        return self._way(vehicle).open_route(a, b)

    def open_seconds(self, vehicle: Vehicle, a: str, b: str) -> float | None:
        """Travel time with no fence at the vehicle's speed, or None when no open road joins a to b."""
        way = self.open_route(vehicle, a, b)
        return None if way is None else way.length / vehicle.speed

    def path_metres(self, vehicle: Vehicle, path: Sequence[str]) -> float:
        """Length of a given path: straight lines for a copter; for a rover each open road's length."""
        return self._way(vehicle).path_metres(path)

    def seconds(self, vehicle: Vehicle, a: str, b: str) -> float | None:
        """Travel time in seconds at the vehicle's speed, or None when unreachable."""
        way = self.route(vehicle, a, b)
        return None if way is None else way.length / vehicle.speed

    def whole_seconds(self, vehicle: Vehicle, a: str, b: str) -> int | None:
        """Travel time rounded up to whole seconds."""
        return self.steps(vehicle, a, b, 1000)

    def steps(self, vehicle: Vehicle, a: str, b: str, step_ms: int) -> int | None:
        """Travel time rounded up to the planner's time grid (steps of `step_ms` milliseconds)."""
        s = self.seconds(vehicle, a, b)
        return None if s is None else up_steps(s, step_ms)


class _Way(Protocol):
    """How a kind of vehicle travels, for a TravelModel."""

    def fenced_graph(self, zones: Sequence[LocalZone]) -> nx.Graph[str]:
        """The legs a fence of these zones allows this kind."""
        ...

    def fence_matters(self, vehicle: Vehicle, a: str, b: str) -> bool:
        """Whether a->b must be searched in the fenced graph rather than taken as with no fence."""
        ...

    def open_route(self, a: str, b: str) -> Route | None:
        """The way from a to b with no fence, or None."""
        ...

    def path_metres(self, path: Sequence[str]) -> float:
        """Length of a given path."""
        ...

    def cut_off(self, zones: Sequence[LocalZone], a: str, b: str) -> str:
        """Why the fence leaves no way from a to b (both points inside it)."""
        ...


class _Flight:
    """A copter flies straight lines; kept out of a zone, around it through the map's points."""

    def __init__(self, model: TravelModel) -> None:
        self.model = model
        self._clear: dict[tuple[tuple[FenceZone, ...], str, str], bool] = {}  # is the straight leg a-b clear

    def fenced_graph(self, zones: Sequence[LocalZone]) -> nx.Graph[str]:
        """Straight lines between the map's points inside the fence (none past ROUTE_POINTS points)."""
        m = self.model.mission.map
        g: nx.Graph[str] = nx.Graph()
        names = [n for n, p in m.points.items() if point_problem(zones, p) is None]
        if len(names) <= ROUTE_POINTS:
            for i, a in enumerate(names):
                for b in names[i + 1 :]:
                    if leg_problem(zones, m.points[a], m.points[b]) is None:
                        g.add_edge(a, b, length=m.distance(a, b))
        return g

    def fence_matters(self, vehicle: Vehicle, a: str, b: str) -> bool:
        key = (self.model.fence(vehicle), a, b)
        if key not in self._clear:
            pts = self.model.mission.map.points
            self._clear[key] = leg_problem(self.model.zones(vehicle), pts[a], pts[b]) is None
        return not self._clear[key]  # a clear straight line is flown as it is

    def open_route(self, a: str, b: str) -> Route | None:
        return Route(path=(a, b), length=self.model.mission.map.distance(a, b))

    def path_metres(self, path: Sequence[str]) -> float:
        return sum(self.model.mission.map.distance(a, b) for a, b in pairwise(path))

    def cut_off(self, zones: Sequence[LocalZone], a: str, b: str) -> str:
        pts = self.model.mission.map.points
        return (
            f"the straight line {a}-{b} {leg_problem(zones, pts[a], pts[b])}, and no way around it through "
            f"the map's points"
        )


class _Drive:
    """A rover drives the shortest open roads; a road that crosses its fence is closed for it."""

    def __init__(self, model: TravelModel) -> None:
        self.model = model

    def fenced_graph(self, zones: Sequence[LocalZone]) -> nx.Graph[str]:
        """The open roads that keep clear of the fence."""
        pts = self.model.mission.map.points
        g: nx.Graph[str] = nx.Graph()
        for a, b, data in self.model.roads.edges(data=True):
            if leg_problem(zones, pts[a], pts[b]) is None:
                g.add_edge(a, b, length=data["length"])
        return g

    def fence_matters(self, vehicle: Vehicle, a: str, b: str) -> bool:
        return True  # any road of the way may cross it

    def open_route(self, a: str, b: str) -> Route | None:
        lengths, paths = self.model.roads_from(a)
        if b not in lengths:
            return None
        return Route(path=tuple(paths[b]), length=lengths[b])

    def path_metres(self, path: Sequence[str]) -> float:
        return sum(self.model.roads[a][b]["length"] for a, b in pairwise(path))

    def cut_off(self, zones: Sequence[LocalZone], a: str, b: str) -> str:
        return f"the fence closes every road from {a} to {b}"


def up_steps(seconds: float, step_ms: int) -> int:
    """The fewest whole steps of `step_ms` milliseconds that last at least `seconds` (float noise aside)."""
    return math.ceil(seconds * 1000 / step_ms - 1e-6)


def down_steps(seconds: float, step_ms: int) -> int:
    """The most whole steps of `step_ms` milliseconds that last at most `seconds` (float noise aside)."""
    return math.floor(seconds * 1000 / step_ms + 1e-6)
