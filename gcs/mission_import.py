"""A mission file from another tool's mission: a QGC `.plan` or a QGC WPL 110 `.waypoints` becomes a route for
one vehicle, as a mission document (the dict `gcs plan` reads from YAML).

The route is a goal `route` whose tasks are the file's located items in order, each at a map point and after the
one before; the planner times each leg from the vehicle's speed (missions/travel.py), so the route's duration
follows from its legs, and a waypoint's hold time (param1) is its task's duration. A QGC Survey arrives as the
items QGC stored for it (vehicles/files), so it becomes the same fixed route of its transects. Home becomes the
origin and the vehicle's start; the geofence and rally points are carried over. Pure: no I/O here.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from elaia.errors import ElaiaError
from missions.model import FenceZone, RallyPoint
from vehicles.files.qgc_plan import MULTIROTOR_TYPES
from vehicles.files.qgc_survey import QgcSurvey
from vehicles.geo import to_local
from vehicles.items import MissionItem

C = mavlink
DEFAULT_LINK = "udpin://0.0.0.0:14550"
ROVER_TYPES = frozenset({C.MAV_TYPE_GROUND_ROVER, C.MAV_TYPE_SURFACE_BOAT})
KIND_SERVICE = {"copter": "fly", "rover": "drive"}
SURVEY_SERVICE = "cam"  # the camera a QGC survey's footprint is given to
# located items the route visits, and which param holds the time spent there (seconds)
_VISITED = {
    C.MAV_CMD_NAV_WAYPOINT: "param1",
    C.MAV_CMD_NAV_SPLINE_WAYPOINT: "param1",
    C.MAV_CMD_NAV_LOITER_TIME: "param1",
    C.MAV_CMD_NAV_LOITER_UNLIM: None,
    C.MAV_CMD_NAV_LOITER_TURNS: None,
    C.MAV_CMD_NAV_LOITER_TO_ALT: None,
}
# items whose part the GCS's own items play (take-off to the vehicle's altitude, the end of the mission)
_GCS_DOES = {C.MAV_CMD_NAV_TAKEOFF, C.MAV_CMD_NAV_LAND, C.MAV_CMD_NAV_RETURN_TO_LAUNCH}
_RELATIVE = frozenset({C.MAV_FRAME_GLOBAL_RELATIVE_ALT, C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT})
_ABSOLUTE = frozenset({C.MAV_FRAME_GLOBAL, C.MAV_FRAME_GLOBAL_INT})


class MissionImportError(ElaiaError):
    """A mission file of another tool that cannot become a mission: says where (line or JSON path) and why."""

    title = "cannot import"


@dataclass(frozen=True, kw_only=True)
class Source:
    """What another tool's file says, read by vehicles/files: items after home, and where each one is."""

    name: str  # the mission's
    source: str  # the file's, for messages
    home: tuple[float, float, float]  # lat, lon, alt (AMSL m)
    items: tuple[MissionItem, ...]
    where: tuple[str, ...]  # per item: "line 5" (.waypoints) or "mission.items[3]" (.plan)
    vehicle_type: int | None = None  # MAV_TYPE, where the file says it
    firmware: str | None = None  # ardupilot | px4, where the file says it
    speed: float | None = None
    geofence: tuple[FenceZone, ...] = ()
    rally: tuple[RallyPoint, ...] = ()
    surveys: tuple[QgcSurvey, ...] = ()  # QGC survey items: each an area and a survey task, not its items


@dataclass(frozen=True, kw_only=True)
class Options:
    """What the command line adds: the vehicle's name, kind, sysid, link and speed."""

    vehicle: str = "v"
    kind: str | None = None  # copter | rover; else from the file's vehicle type (or a take-off in it)
    sysid: int = 1
    link: str = DEFAULT_LINK
    speed: float | None = None  # else the file's first DO_CHANGE_SPEED, its hover/cruise speed, default_speed
    default_speed: float = 5.0  # QGroundControl's hover speed


@dataclass(frozen=True, kw_only=True)
class Imported:
    document: dict[str, Any]
    notes: tuple[str, ...] = field(default=())  # what was not carried over, and why


def _kind(src: Source, opts: Options) -> str:
    if opts.kind is not None:
        return opts.kind
    if src.vehicle_type is not None:
        if src.vehicle_type in MULTIROTOR_TYPES:
            return "copter"
        if src.vehicle_type in ROVER_TYPES:
            return "rover"
        entry = C.enums["MAV_TYPE"].get(src.vehicle_type)
        name = entry.name if entry else str(src.vehicle_type)
        raise MissionImportError(
            f"{src.source}: mission.vehicleType {src.vehicle_type} ({name}): this GCS flies copters and rovers; "
            "say which with --kind"
        )
    return "copter" if any(it.command == C.MAV_CMD_NAV_TAKEOFF for it in src.items) else "rover"


def _altitude(src: Source, it: MissionItem) -> float | None:
    """The item's altitude above home, where its frame says how."""
    if it.frame in _RELATIVE:
        return it.z
    if it.frame in _ABSOLUTE:
        return it.z - src.home[2]
    return None


def _round(v: float) -> float:
    return round(v, 3)  # millimetres: the wire's 1e-7 degrees are 11 mm


def _zone(z: FenceZone) -> dict[str, Any]:
    if z.center is not None:
        return {"inclusion": z.inclusion, "circle": {"center": list(z.center), "radius": z.radius}}
    return {"inclusion": z.inclusion, "polygon": [list(v) for v in z.polygon]}


def mission_document(src: Source, opts: Options = Options()) -> Imported:
    """The mission document of a route for one vehicle; MissionImportError names the item that cannot be read."""
    kind = _kind(src, opts)
    service = KIND_SERVICE[kind]
    lat0, lon0, alt0 = src.home
    points: dict[str, list[float]] = {"home": [0.0, 0.0]}
    tasks: dict[str, Any] = {}
    notes: list[str] = []
    altitude = speed = None
    areas: dict[str, Any] = {}
    surveyed = {s.first: s for s in src.surveys}
    inside = {seq for s in src.surveys for seq in range(s.first, s.last + 1)}
    for it, where in zip(src.items, src.where, strict=True):
        if it.seq in surveyed:
            s = surveyed[it.seq]
            name = f"survey{len(areas) + 1}"
            areas[name] = {"polygon": [[_round(c) for c in to_local(lat0, lon0, a, b)] for a, b in s.polygon]}
            if kind == "rover":
                areas[name]["ground"] = True
            if altitude is None and s.altitude > 0:
                altitude = s.altitude
            surveyed_task: dict[str, Any] = {
                "survey": {
                    "area": name,
                    "service": SURVEY_SERVICE,
                    "overlap": {"side": 0, "front": 0},
                    "angle": s.angle,
                    "turnaround": s.turnaround,
                }
            }
            if tasks:
                surveyed_task["after"] = [next(reversed(tasks))]
            surveyed_task["recipes"] = [{"name": "survey", "needs": {service: 1, SURVEY_SERVICE: 1}}]
            tasks[name] = surveyed_task
            footprint = [s.spacing, s.trigger]  # no overlap: the lanes and photos at QGC's distances
        if it.seq in inside:
            continue
        entry = C.enums["MAV_CMD"].get(it.command)
        if entry is None:
            raise MissionImportError(f"{src.source}: {where}: unknown MAVLink command {it.command}")
        label = entry.name.removeprefix("MAV_CMD_")
        if it.command in _GCS_DOES:
            if it.command == C.MAV_CMD_NAV_TAKEOFF and altitude is None:
                altitude = _altitude(src, it)
            continue
        if it.command == C.MAV_CMD_DO_CHANGE_SPEED and speed is None and (it.param2 or 0) > 0:
            speed = it.param2  # the speed the route is flown at
            continue
        if it.command not in _VISITED:
            notes.append(f"{where}: {label} not carried over (no task of this mission does it)")
            continue
        if it.x == 0.0 and it.y == 0.0:
            notes.append(f"{where}: {label} at latitude/longitude 0 (where the vehicle is) not carried over")
            continue
        if altitude is None:
            altitude = _altitude(src, it)
        param = _VISITED[it.command]
        hold = max(0.0, float((getattr(it, param) if param else None) or 0.0))
        east, north = to_local(lat0, lon0, it.x, it.y)
        here = [_round(east), _round(north)]
        if tasks and points.get(last := next(reversed(tasks))) == here:  # the same place again: one task, held longer
            recipe = tasks[last]["recipes"][0]
            recipe["duration"] = [recipe["duration"][0] + hold] * 2
            continue
        if param is None:
            notes.append(f"{where}: {label} becomes a waypoint (the route goes on)")
        name = f"item{it.seq}"
        points[name] = here
        task: dict[str, Any] = {"at": name}
        if tasks:
            task["after"] = [next(reversed(tasks))]
        task["recipes"] = [{"name": "reach", "needs": {service: 1}, "duration": [hold, hold]}]
        tasks[name] = task
    if not tasks:
        raise MissionImportError(f"{src.source}: no waypoint to fly (a route needs at least one located waypoint)")
    vehicle: dict[str, Any] = {
        "kind": kind,
        "sysid": opts.sysid,
        "link": opts.link,
        **({"firmware": src.firmware} if src.firmware else {}),
        "start": "home",
        "speed": opts.speed or speed or src.speed or opts.default_speed,
        "services": {service: 1, **({SURVEY_SERVICE: 1} if areas else {})},
    }
    if areas:
        vehicle["sensors"] = {SURVEY_SERVICE: {"footprint": footprint}}
    if kind == "copter" and altitude is not None and altitude > 0:
        vehicle["altitude"] = _round(altitude)
    doc: dict[str, Any] = {
        "mission": src.name,
        "origin": {"lat": lat0, "lon": lon0, "alt": alt0},
        "map": {"points": points},
        **({"areas": areas} if areas else {}),
        "vehicles": {opts.vehicle: vehicle},
        "goals": {"route": {"all": list(tasks)}},
        "tasks": tasks,
    }
    if kind == "rover":  # a rover drives roads: the legs of its route
        names = list(points)
        doc["map"]["roads"] = [[a, b] for a, b in itertools.pairwise(names)]
    if src.geofence:
        doc["geofence"] = [_zone(z) for z in src.geofence]
    if src.rally:
        doc["rally"] = [[p.lat, p.lon, p.alt] for p in src.rally]
    return Imported(document=doc, notes=tuple(notes))


def fence_zones(items: Sequence[MissionItem], source: str) -> tuple[FenceZone, ...]:
    """Fence items (a polygon's vertices each with its size in param1, a circle with its radius) as zones."""
    vertex = {C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION: True, C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION: False}
    circle = {C.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION: True, C.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION: False}
    zones: list[FenceZone] = []
    i = 0
    while i < len(items):
        it = items[i]
        if it.command in circle:
            zones.append(FenceZone(inclusion=circle[it.command], center=(it.x, it.y), radius=it.param1 or 0.0))
            i += 1
        elif it.command in vertex:
            size = int(it.param1 or 0)
            ring = items[i : i + size]
            if size < 3 or len(ring) < size or any(v.command != it.command for v in ring):
                raise MissionImportError(
                    f"{source}: item {it.seq}: a polygon of {size} vertices is not followed by them"
                )
            zones.append(FenceZone(inclusion=vertex[it.command], polygon=tuple((v.x, v.y) for v in ring)))
            i += size
        elif it.command == C.MAV_CMD_NAV_FENCE_RETURN_POINT:
            i += 1  # ArduPilot's return point: the mission's home serves
        else:
            raise MissionImportError(f"{source}: item {it.seq}: command {it.command} is not a fence item")
    return tuple(zones)


def rally_points(items: Sequence[MissionItem], home_alt: float) -> tuple[RallyPoint, ...]:
    """Rally items as points above home."""
    return tuple(RallyPoint(lat=it.x, lon=it.y, alt=it.z if it.frame in _RELATIVE else it.z - home_alt) for it in items)
