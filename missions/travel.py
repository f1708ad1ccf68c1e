"""Travel times and paths: copters fly straight lines, rovers drive the shortest open road path."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import networkx as nx

from missions.model import Mission, Vehicle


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

    @cached_property
    def roads(self) -> nx.Graph:
        """The undirected road graph without blocked roads, weighted by length (road points only)."""
        m = self.mission.map
        closed = {frozenset(b) for b in m.blocked}
        g = nx.Graph()
        for r in m.roads:
            if frozenset((r.a, r.b)) in closed:
                continue
            length = r.length if r.length is not None else m.distance(r.a, r.b)
            if not g.has_edge(r.a, r.b) or g[r.a][r.b]["length"] > length:
                g.add_edge(r.a, r.b, length=length)
        return g

    def _roads_from(self, a: str) -> tuple[dict[str, float], dict[str, list[str]]]:
        """Shortest road lengths and paths from `a` to every point it reaches (searched once)."""
        if a not in self._from:
            if a in self.roads:
                self._from[a] = nx.single_source_dijkstra(self.roads, a, weight="length")
            else:
                self._from[a] = ({a: 0.0}, {a: [a]})
        return self._from[a]

    def route(self, vehicle: Vehicle, a: str, b: str) -> Route | None:
        """The way from a to b for this vehicle, or None when it cannot get there."""
        if a == b:
            return Route(path=(a,), length=0.0)
        if vehicle.kind == "copter":
            return Route(path=(a, b), length=self.mission.map.distance(a, b))
        lengths, paths = self._roads_from(a)
        if b not in lengths:
            return None
        return Route(path=tuple(paths[b]), length=lengths[b])

    def seconds(self, vehicle: Vehicle, a: str, b: str) -> float | None:
        """Travel time in seconds at the vehicle's speed, or None when unreachable."""
        if a == b:
            return 0.0
        if vehicle.kind == "copter":
            return self.mission.map.distance(a, b) / vehicle.speed
        length = self._roads_from(a)[0].get(b)
        return None if length is None else length / vehicle.speed

    def whole_seconds(self, vehicle: Vehicle, a: str, b: str) -> int | None:
        """Travel time rounded up to whole seconds."""
        return self.steps(vehicle, a, b, 1000)

    def steps(self, vehicle: Vehicle, a: str, b: str, step_ms: int) -> int | None:
        """Travel time rounded up to the planner's time grid (steps of `step_ms` milliseconds)."""
        s = self.seconds(vehicle, a, b)
        return None if s is None else up_steps(s, step_ms)


def up_steps(seconds: float, step_ms: int) -> int:
    """The fewest whole steps of `step_ms` milliseconds that last at least `seconds` (float noise aside)."""
    return math.ceil(seconds * 1000 / step_ms - 1e-6)


def down_steps(seconds: float, step_ms: int) -> int:
    """The most whole steps of `step_ms` milliseconds that last at most `seconds` (float noise aside)."""
    return math.floor(seconds * 1000 / step_ms + 1e-6)
