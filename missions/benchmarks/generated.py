"""Seeded generator of realistic team missions of growing size, feasible by construction.

A mission has points on a map joined by roads (one of them blocked, never a bridge of the road
graph), copters and rovers with several services, colours and consumables, tasks with several
recipes, precedence chains, windows, latencies and optional tasks. Feasibility is by
construction: while generating, a greedy witness plan is built (each task staffed by its first
recipe, vehicles one task at a time, travelling between points) and every window, latency and
budget is set loose enough around that witness, so the witness satisfies the mission.
"""

from __future__ import annotations

import math
import random
from collections.abc import Sequence
from dataclasses import dataclass

import networkx as nx

from missions.model import (
    Colour,
    Map,
    Mission,
    Origin,
    Recipe,
    Road,
    Task,
    Vehicle,
    Weights,
    Window,
)
from missions.travel import TravelModel

# (sizes of the suite) tasks × vehicles
SIZES: tuple[tuple[int, int], ...] = ((10, 4), (25, 6), (50, 10), (100, 20), (150, 30), (200, 40))
QUICK_SIZES: tuple[tuple[int, int], ...] = ((10, 4), (25, 6), (50, 10))

# task kinds: each a list of recipes (needs, duration range, cost); the first is the witness's
_KINDS: dict[str, tuple[tuple[dict[str, int], tuple[int, int], float], ...]] = {
    "photo": (({"cam_eo": 1}, (20, 40), 1.0), ({"cam_ir": 1}, (30, 50), 1.5)),
    "stereo": (({"cam_eo": 2}, (30, 60), 2.0), ({"cam_eo": 1, "cam_ir": 1}, (40, 70), 2.5)),
    "survey": (({"lidar": 1}, (60, 120), 2.0), ({"cam_eo": 1, "radio": 1}, (80, 150), 1.5)),
    "sample": (({"sampler": 1}, (40, 90), 2.0), ({"gripper": 1, "cam_eo": 1}, (60, 120), 3.0)),
    "relay": (({"radio": 1}, (30, 90), 0.5),),
    "mark": (({"marker": 1, "drive": 1}, (20, 40), 1.0), ({"gripper": 1}, (30, 60), 1.0)),
}
_CONSUMES = {
    "cam_eo": ("battery", 8.0),
    "cam_ir": ("battery", 10.0),
    "radio": ("battery", 4.0),
    "sampler": ("vials", 1.0),
}
_SIDE = 3000.0  # metres, the map is a square


@dataclass(frozen=True, kw_only=True)
class GeneratedSpec:
    tasks: int
    vehicles: int
    seed: int

    @property
    def name(self) -> str:
        return f"gen_t{self.tasks}_v{self.vehicles}_s{self.seed}"


def _map(rng: random.Random, n_points: int) -> Map:
    points = {"base": (0.0, 0.0)}
    for i in range(n_points):
        points[f"p{i}"] = (round(rng.uniform(-_SIDE / 2, _SIDE / 2), 1), round(rng.uniform(-_SIDE / 2, _SIDE / 2), 1))
    names = list(points)
    dist = {(a, b): math.dist(points[a], points[b]) for a in names for b in names}
    g: nx.Graph[str] = nx.Graph()
    for a in names:  # each point to its three nearest neighbours, then a spanning tree for connectivity
        for b in sorted((b for b in names if b != a), key=lambda b: dist[a, b])[:3]:
            g.add_edge(a, b, weight=dist[a, b])
    complete: nx.Graph[str] = nx.Graph()
    complete.add_weighted_edges_from((a, b, dist[a, b]) for a in names for b in names if a < b)
    for a, b in nx.minimum_spanning_edges(complete, data=False):
        g.add_edge(a, b, weight=dist[a, b])
    roads = []
    for a, b in sorted(tuple(sorted(e)) for e in g.edges):
        winding = rng.random() < 0.3  # some roads are longer than the straight line
        roads.append(Road(a=a, b=b, length=round(dist[a, b] * 1.4, 1) if winding else None))
    bridges = {frozenset(e) for e in nx.bridges(g)}
    closable = [(r.a, r.b) for r in roads if frozenset((r.a, r.b)) not in bridges]
    blocked = (rng.choice(closable),) if closable else ()
    return Map(points=points, roads=tuple(roads), blocked=blocked)


def _fleet(rng: random.Random, n: int) -> dict[str, Vehicle]:
    vehicles = {}
    for i in range(n):
        copter = i % 5 < 3  # three copters for two rovers
        name = f"{'uav' if copter else 'ugv'}{i + 1}"
        if copter:
            services = {"cam_eo": 1, "radio": 1}
            if rng.random() < 0.5:
                services["cam_ir"] = 1
            colours = (Colour(name="gimbal", capacity=1, uses=("cam_eo", "cam_ir")),)
            consumables = {"battery": 0.0}  # sized once the witness plan is known
        else:
            services = {"drive": 1}
            for s in ("lidar", "sampler", "gripper", "marker", "radio"):
                if rng.random() < 0.5:
                    services[s] = 1
            colours = (Colour(name="power", capacity=2, uses=None),)
            consumables = {"vials": 0.0} if "sampler" in services else {}
        vehicles[name] = Vehicle(
            name=name,
            kind="copter" if copter else "rover",
            sysid=i + 1,
            link="udpin://127.0.0.1:14550",
            start="base",
            speed=rng.choice((8.0, 10.0, 12.0)) if copter else rng.choice((3.0, 4.0, 5.0)),
            services=services,
            colours=colours,
            consumables=consumables,
        )
    # every service some kind of task needs is on at least one vehicle of the right kind
    first, rover = vehicles["uav1"], next((v for v in vehicles.values() if v.kind == "rover"), None)
    first.services.setdefault("cam_ir", 1)
    if rover is not None:
        for s in ("lidar", "sampler", "gripper", "marker"):
            rover.services.setdefault(s, 1)
        rover.consumables.setdefault("vials", 0.0)
    return vehicles


def generate(spec: GeneratedSpec) -> Mission:
    """A feasible mission of `spec.tasks` tasks and `spec.vehicles` vehicles, the same for the same seed."""
    rng = random.Random(f"{spec.seed}:{spec.tasks}:{spec.vehicles}")
    the_map = _map(rng, max(4, spec.tasks // 3))
    vehicles = _fleet(rng, max(4, spec.vehicles))
    empty = Mission(
        name=spec.name, origin=Origin(lat=43.56, lon=1.47), weights=Weights(), map=the_map, vehicles=vehicles, tasks={}
    )
    travel = TravelModel(empty)
    free = {v: 0.0 for v in vehicles}  # witness: when and where each vehicle is free
    pos = {v: "base" for v in vehicles}
    used: dict[str, dict[str, float]] = {v: {} for v in vehicles}
    ends: dict[str, float] = {}
    tasks: dict[str, Task] = {}
    points = [p for p in the_map.points if p != "base"]
    chain: list[str] = []
    kinds = sorted(_KINDS)
    for i in range(spec.tasks):
        name = f"t{i + 1:03d}"
        at = rng.choice(points)
        kind = rng.choice(kinds)
        options = _KINDS[kind]
        needs, (dlo, _), _ = options[0]
        staff, ready = _staff(needs, vehicles, travel, free, pos, at)
        after: tuple[str, ...] = ()
        if chain and rng.random() < 0.6:  # continue a precedence chain
            after = (chain[-1],)
            ready = max(ready, ends[chain[-1]])
        start = math.ceil(ready)
        end = start + dlo
        for vn in staff:
            free[vn], pos[vn] = end, at
            for service in staff[vn]:
                if service in _CONSUMES:
                    res, q = _CONSUMES[service]
                    used[vn][res] = used[vn].get(res, 0.0) + q
        ends[name] = end
        chain = [*chain, name] if after else [name]
        recipes = _recipes(kind, options)
        window = Window()
        if rng.random() < 0.25:  # a deadline, loose around the witness
            window = Window(end=(0.0, float(math.ceil(end * 1.5 + 300))))
        elif rng.random() < 0.1:
            window = Window(start=(float(math.floor(start * 0.5)), float(start + 600)))
        optional = rng.random() < 0.15
        tasks[name] = Task(
            name=name, recipes=tuple(recipes), at=at, after=after, window=window, optional=optional, max_latency=None
        )
        if optional:  # a reward for doing it
            tasks[name] = Task(
                name=name,
                recipes=tuple(
                    Recipe(
                        name=r.name, needs=r.needs, duration=r.duration, cost=r.cost, consumes=r.consumes, reward=50.0
                    )
                    for r in recipes
                ),
                at=at,
                after=after,
                window=window,
                optional=True,
            )
    final = _latencies(rng, tasks, ends)
    sized = _budgets(vehicles, used)
    return Mission(
        name=spec.name,
        origin=empty.origin,
        weights=Weights(time=1.0, reward=1.0, cost=10.0),
        map=the_map,
        vehicles=sized,
        tasks=final,
        source=spec.name,
    )


def _staff(
    needs: dict[str, int],
    vehicles: dict[str, Vehicle],
    travel: TravelModel,
    free: dict[str, float],
    pos: dict[str, str],
    at: str,
) -> tuple[dict[str, dict[str, int]], float]:
    """The witness recipe staffed: for each unit, the vehicle that can start it earliest; and when all can."""
    staff: dict[str, dict[str, int]] = {}
    ready = 0.0
    for service, units in needs.items():
        for _ in range(units):
            best = None
            for vn, v in vehicles.items():
                mine = staff.get(vn, {})
                if service in mine or not v.services.get(service) or not _fits(v, {**mine, service: 1}):
                    continue
                s = travel.seconds(v, pos[vn], at)
                if s is None:
                    continue
                t = free[vn] + s
                if best is None or t < best[0]:
                    best = (t, vn)
            if best is None:
                raise AssertionError(f"generator: no vehicle offers {service}")  # _fleet guarantees one
            ready = max(ready, best[0])
            staff.setdefault(best[1], {})[service] = 1
    return staff, ready


def _recipes(kind: str, options: Sequence[tuple[dict[str, int], tuple[int, int], float]]) -> list[Recipe]:
    """The recipes of a task of this kind, consuming what their services use."""
    recipes = []
    for k, (rneeds, (lo, hi), cost) in enumerate(options):
        consumes: dict[str, float] = {}
        for service in rneeds:
            if service in _CONSUMES:
                res, q = _CONSUMES[service]
                consumes[res] = q
        recipes.append(
            Recipe(
                name=f"{kind}{k + 1}",
                needs=dict(rneeds),
                duration=(float(lo), float(hi)),
                cost=cost,
                consumes=consumes,
            )
        )
    return recipes


def _latencies(rng: random.Random, tasks: dict[str, Task], ends: dict[str, float]) -> dict[str, Task]:
    """A loose max_latency on some chain links, above the witness gap."""
    succ: dict[str, list[str]] = {}
    for t in tasks.values():
        for p in t.after:
            succ.setdefault(p, []).append(t.name)
    final = {}
    for name, t in tasks.items():
        if name in succ and rng.random() < 0.2:
            starts = [_witness_start(ends, tasks[s]) for s in succ[name]]
            gap = max(starts) - ends[name]
            t = Task(
                name=t.name,
                recipes=t.recipes,
                at=t.at,
                after=t.after,
                window=t.window,
                optional=t.optional,
                max_latency=float(math.ceil(gap + 900)),
            )
        final[name] = t
    return final


def _budgets(vehicles: dict[str, Vehicle], used: dict[str, dict[str, float]]) -> dict[str, Vehicle]:
    """The vehicles with consumables sized to the witness's use and some room."""
    sized = {}
    for vn, v in vehicles.items():
        budget = {res: float(math.ceil(used[vn].get(res, 0.0) * 1.5 + 20)) for res in v.consumables}
        sized[vn] = Vehicle(
            name=v.name,
            kind=v.kind,
            sysid=v.sysid,
            link=v.link,
            start=v.start,
            speed=v.speed,
            services=v.services,
            colours=v.colours,
            consumables=budget,
        )
    return sized


def _fits(v: Vehicle, services: dict[str, int]) -> bool:
    return all(sum(n for s, n in services.items() if c.covers(s)) <= c.capacity for c in v.colours)


def _witness_start(ends: dict[str, float], task: Task) -> float:
    # a successor's witness start is its end minus its witness duration (the first recipe's shortest)
    return ends[task.name] - task.recipes[0].duration[0]


def suite(seed: int = 1, *, quick: bool = False) -> list[GeneratedSpec]:
    """The sizes of the generated suite, smallest first."""
    return [GeneratedSpec(tasks=t, vehicles=v, seed=seed) for t, v in (QUICK_SIZES if quick else SIZES)]
