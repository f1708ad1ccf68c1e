"""The mission model: frozen values loaded from `mission.yaml` (see `missions.loader`)."""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any, Literal

from missions.errors import Problem

Kind = Literal["copter", "rover"]
EventKind = Literal["predicted", "identified", "unidentified"]
GoalOp = Literal["all", "any"]


@dataclass(frozen=True, kw_only=True)
class Origin:
    lat: float
    lon: float
    alt: float = 0.0


@dataclass(frozen=True, kw_only=True)
class Weights:
    """Objective factors: time (makespan), reward (achieved goals), cost (recipes)."""

    time: float = 1.0
    reward: float = 1.0
    cost: float = 1.0


@dataclass(frozen=True, kw_only=True)
class Road:
    a: str
    b: str
    length: float | None = None  # None: the straight distance between the two points


@dataclass(frozen=True, kw_only=True)
class Map:
    points: dict[str, tuple[float, float]] = field(default_factory=dict)
    roads: tuple[Road, ...] = ()
    blocked: tuple[tuple[str, str], ...] = ()

    def distance(self, a: str, b: str) -> float:
        (xa, ya), (xb, yb) = self.points[a], self.points[b]
        return math.hypot(xb - xa, yb - ya)


@dataclass(frozen=True, kw_only=True)
class Colour:
    """An internal usage constraint: at most `capacity` units in use at once among `uses`."""

    name: str
    capacity: int
    uses: tuple[str, ...] | None  # None means every service of the vehicle ("all")

    def covers(self, service: str) -> bool:
        return self.uses is None or service in self.uses


@dataclass(frozen=True, kw_only=True)
class FenceZone:
    """A geofence zone in degrees: a polygon (3+ vertices) or a circle (centre and radius in metres)."""

    inclusion: bool  # True: stay inside; False: keep out
    polygon: tuple[tuple[float, float], ...] = ()  # (lat, lon) vertices, in order
    center: tuple[float, float] | None = None  # (lat, lon) of a circle
    radius: float | None = None  # metres, a circle's

    @property
    def is_circle(self) -> bool:
        return self.center is not None


@dataclass(frozen=True, kw_only=True)
class RallyPoint:
    """A place to return to instead of home (MAV_CMD_NAV_RALLY_POINT); alt in metres above home."""

    lat: float
    lon: float
    alt: float


@dataclass(frozen=True, kw_only=True)
class Area:
    """A surface to survey, in metres east/north of origin: an outer ring and the holes not to be covered."""

    name: str
    polygon: tuple[tuple[float, float], ...]
    holes: tuple[tuple[tuple[float, float], ...], ...] = ()
    ground: bool = False  # rovers may drive it


@dataclass(frozen=True, kw_only=True)
class Footprint:
    """What one photo of a sensor covers on the ground, metres across and along the track."""

    across: float
    along: float


@dataclass(frozen=True, kw_only=True)
class Survey:
    """A task's `survey:`: cover `area` with the footprint of `service`, lanes at `angle` (degrees from north)."""

    area: str
    service: str
    side: float = 0.2  # side overlap of neighbouring lanes
    front: float = 0.3  # front overlap of successive photos
    angle: float = 0.0  # lane heading, degrees clockwise from north (as QGC's grid angle)
    pieces: int | None = None  # how many pieces the area is cut into; None: from the fleet
    turnaround: float = 10.0  # metres flown past each lane end, outside the area
    # the vehicles (missions.survey.pieces.Flyer) its pieces were cut for, set as the mission is expanded: a
    # repair's mission, with a vehicle lost or left out, still lays the pieces out as they were cut
    fleet: tuple[Any, ...] = ()


@dataclass(frozen=True, kw_only=True)
class Vehicle:
    name: str
    kind: Kind
    sysid: int
    link: str
    start: str
    speed: float
    services: dict[str, int]
    colours: tuple[Colour, ...] = ()
    consumables: dict[str, float] = field(default_factory=dict)
    altitude: float | None = None  # cruise altitude above home (m); None: the kind's default
    geofence: tuple[FenceZone, ...] | None = None  # None: the mission's
    rally: tuple[RallyPoint, ...] | None = None  # None: the mission's
    firmware: str | None = None  # ardupilot | px4 as the file states it; None: known from its HEARTBEAT
    sensors: dict[str, Footprint] = field(default_factory=dict)  # service -> its photo's footprint


@dataclass(frozen=True, kw_only=True)
class ServiceCommand:
    """A mission file's mapping of a service to the MAVLink command that performs it (by MAV_CMD name)."""

    service: str
    command: str
    params: tuple[float | None, ...] = ()
    end_params: tuple[float | None, ...] | None = None  # sent when the task ends (e.g. relay off)


@dataclass(frozen=True, kw_only=True)
class Recipe:
    name: str
    needs: dict[str, int]
    duration: tuple[float, float]
    reward: float = 0.0
    cost: float = 0.0
    consumes: dict[str, float] = field(default_factory=dict)
    vehicle: str | None = None  # only this vehicle may serve it (a survey piece's duration is its own)

    def open_to(self, vehicle: str) -> bool:
        """Whether `vehicle` may lend units to this recipe."""
        return self.vehicle is None or self.vehicle == vehicle


@dataclass(frozen=True, kw_only=True)
class Window:
    start: tuple[float, float] | None = None  # earliest/latest start
    end: tuple[float, float] | None = None  # earliest/latest end


@dataclass(frozen=True, kw_only=True)
class Task:
    name: str
    recipes: tuple[Recipe, ...]
    at: str | None = None
    after: tuple[str, ...] = ()
    max_latency: float | None = None
    window: Window = Window()
    optional: bool = False
    survey: Survey | None = None  # a survey task as the file writes it (the planner sees its pieces)
    piece: tuple[str, int] | None = None  # a survey piece: (its survey task, its number from 1)

    def recipe(self, name: str) -> Recipe:
        for r in self.recipes:
            if r.name == name:
                return r
        raise KeyError(f"task {self.name} has no recipe {name}")


@dataclass(frozen=True, kw_only=True)
class Goal:
    name: str
    op: GoalOp
    children: tuple[str, ...]  # goal names or task names


@dataclass(frozen=True, kw_only=True)
class Event:
    """An event foreseen at mission preparation (paper: predicted / identified)."""

    name: str
    kind: EventKind
    affects_service: str | None = None
    affects_vehicle: str | None = None
    task: str | None = None  # predicted: the task whose outcome is uncertain
    alternative: tuple[str, ...] = ()  # predicted: the tasks of the alternative course


@dataclass(frozen=True, kw_only=True)
class Mission:
    name: str
    origin: Origin
    weights: Weights
    map: Map
    vehicles: dict[str, Vehicle]
    tasks: dict[str, Task]
    goals: dict[str, Goal] = field(default_factory=dict)
    events: tuple[Event, ...] = ()
    reactions: dict[str, str] = field(default_factory=dict)
    commands: dict[str, ServiceCommand] = field(default_factory=dict)
    source: str = "<mission>"
    # The planner's time grid in seconds (a whole number of milliseconds). The loader sets it from
    # the file's `resolution:` or from the times the file writes (see `time_grid_ms`); None: the
    # planner derives it from the times, as the loader does.
    resolution: float | None = None
    warnings: tuple[Problem, ...] = ()  # what the loader accepted but the operator should know
    geofence: tuple[FenceZone, ...] = ()  # every vehicle's, unless it has its own
    rally: tuple[RallyPoint, ...] = ()
    areas: dict[str, Area] = field(default_factory=dict)
    # the survey tasks as the file writes them; `tasks` holds their pieces in their place (missions.survey)
    surveys: dict[str, Task] = field(default_factory=dict)

    def fence_of(self, vehicle: str) -> tuple[FenceZone, ...]:
        """The geofence a vehicle flies with: its own if the file gives it one, else the mission's."""
        own = self.vehicles[vehicle].geofence
        return self.geofence if own is None else own

    def rally_of(self, vehicle: str) -> tuple[RallyPoint, ...]:
        """The rally points a vehicle is given: its own if the file gives them, else the mission's."""
        own = self.vehicles[vehicle].rally
        return self.rally if own is None else own

    def root_goals(self) -> tuple[str, ...]:
        """Goals that are no other goal's child: the mission's objectives."""
        children = {c for g in self.goals.values() for c in g.children}
        return tuple(g for g in self.goals if g not in children)

    def required_tasks(self) -> frozenset[str]:
        """The tasks every plan must schedule (docs/design.md, "Semantics": goals).

        A task is required unless `optional` when it sits under no goal at all, or when a root goal
        reaches it through `all` nodes only; a task only under `any` nodes is the planner's choice.
        """
        in_goal = {c for g in self.goals.values() for c in g.children if c in self.tasks}
        forced: set[str] = set()
        seen: set[str] = set()
        stack = [r for r in self.root_goals() if self.goals[r].op == "all"]
        while stack:
            name = stack.pop()
            if name in seen:
                continue
            seen.add(name)
            for c in self.goals[name].children:
                if c in self.tasks:
                    forced.add(c)
                elif self.goals[c].op == "all":
                    stack.append(c)
        return frozenset(n for n, t in self.tasks.items() if not t.optional and (n in forced or n not in in_goal))

    def time_values(self) -> Iterator[tuple[str, float]]:
        """(key path, seconds) of every time the file writes: durations, windows, latencies."""
        for name, t in self.tasks.items():
            p = f"tasks.{name}"
            for i, r in enumerate(t.recipes):
                for j, x in enumerate(r.duration):
                    yield f"{p}.recipes[{i}].duration[{j}]", x
            for key, w in (("start", t.window.start), ("end", t.window.end)):
                if w is not None:
                    for j, x in enumerate(w):
                        yield f"{p}.window.{key}[{j}]", x
            if t.max_latency is not None:
                yield f"{p}.max_latency", t.max_latency


def whole_ms(seconds: float) -> int | None:
    """The value in whole milliseconds, or None when it is finer than a millisecond."""
    ms = round(seconds * 1000)
    return ms if abs(seconds * 1000 - ms) <= 1e-6 * max(1.0, abs(seconds * 1000)) else None


def time_grid_ms(mission: Mission) -> int:
    """The planner's time step in milliseconds: the file's `resolution`, else the coarsest step
    (at most one second) on which every time the mission writes lies exactly.

    >>> from math import gcd
    >>> gcd(1000, 20500), gcd(1000, 10400)   # 20.5 s plans on 0.5 s, 10.4 s on 0.2 s
    (500, 200)
    """
    if mission.resolution is not None:
        return max(1, round(mission.resolution * 1000))
    step = 1000
    for _, x in mission.time_values():
        ms = round(x * 1000)  # a value finer than a millisecond (not from the loader) is kept inward
        step = math.gcd(step, ms) if ms else step
    return step
