"""Geofence geometry in the mission's local frame (metres east/north of origin): is a point or a straight
leg allowed by a vehicle's inclusion and exclusion zones. Pure functions, no I/O.

A vehicle must stay inside every inclusion zone and out of every exclusion zone, as ArduPilot's
AC_PolyFence_loader checks them (inside each inclusion zone, outside each exclusion zone). A leg that
touches an exclusion zone's edge counts as crossing it: the planner keeps clear, never grazes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from missions.model import FenceZone, Origin, Vehicle

EARTH_RADIUS = 6_378_137.0  # m, WGS-84, as vehicles.geo and the loader convert the local frame
Point = tuple[float, float]  # (east, north) in metres


@dataclass(frozen=True, kw_only=True)
class LocalZone:
    """A zone in metres: a polygon (vertices in order) or a circle; `label` names it for the operator."""

    inclusion: bool
    label: str
    polygon: tuple[Point, ...] = ()
    center: Point | None = None
    radius: float = 0.0

    @property
    def what(self) -> str:
        """E.g. "exclusion circle geofence[1]"."""
        shape = "circle" if self.center is not None else "polygon"
        return f"{'inclusion' if self.inclusion else 'exclusion'} {shape} {self.label}"


def to_local(origin: Origin, lat: float, lon: float) -> Point:
    """Degrees to metres east/north of origin (flat earth, the inverse of vehicles.geo.to_latlon)."""
    north = math.radians(lat - origin.lat) * EARTH_RADIUS
    cos = math.cos(math.radians(origin.lat))
    east = math.radians(lon - origin.lon) * EARTH_RADIUS * cos
    return east, north


def local_zones(origin: Origin, zones: Sequence[FenceZone], path: str = "geofence") -> tuple[LocalZone, ...]:
    """The zones in the local frame, each labelled with its key path in the file (`path[i]`)."""
    out = []
    for i, z in enumerate(zones):
        label = f"{path}[{i}]"
        if z.center is not None:
            out.append(
                LocalZone(
                    inclusion=z.inclusion,
                    label=label,
                    center=to_local(origin, *z.center),
                    radius=float(z.radius or 0.0),
                )
            )
        else:
            out.append(
                LocalZone(
                    inclusion=z.inclusion,
                    label=label,
                    polygon=tuple(to_local(origin, lat, lon) for lat, lon in z.polygon),
                )
            )
    return tuple(out)


def fence_path(vehicle: Vehicle) -> str:
    """Where the vehicle's geofence is written in the file: its own, or the mission's."""
    return "geofence" if vehicle.geofence is None else f"vehicles.{vehicle.name}.geofence"


def inside(zone: LocalZone, p: Point) -> bool:
    """Whether p lies inside the zone (a polygon by the even-odd rule)."""
    if zone.center is not None:
        return math.dist(p, zone.center) < zone.radius
    x, y = p
    hit = False
    ring = zone.polygon
    for (x1, y1), (x2, y2) in zip(ring, ring[1:] + ring[:1], strict=True):
        if (y1 > y) != (y2 > y) and x < x1 + (y - y1) * (x2 - x1) / (y2 - y1):
            hit = not hit
    return hit


def _cross(o: Point, a: Point, b: Point) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def _on(p: Point, a: Point, b: Point) -> bool:
    return min(a[0], b[0]) <= p[0] <= max(a[0], b[0]) and min(a[1], b[1]) <= p[1] <= max(a[1], b[1])


def segments_meet(a: Point, b: Point, c: Point, d: Point) -> bool:
    """Whether segments ab and cd share a point (touching counts)."""
    d1, d2, d3, d4 = _cross(c, d, a), _cross(c, d, b), _cross(a, b, c), _cross(a, b, d)
    if ((d1 > 0) != (d2 > 0)) and ((d3 > 0) != (d4 > 0)) and 0 not in (d1, d2, d3, d4):
        return True
    return (
        (d1 == 0 and _on(a, c, d))
        or (d2 == 0 and _on(b, c, d))
        or (d3 == 0 and _on(c, a, b))
        or (d4 == 0 and _on(d, a, b))
    )


def _distance_to_segment(p: Point, a: Point, b: Point) -> float:
    (ax, ay), (bx, by) = a, b
    dx, dy = bx - ax, by - ay
    length2 = dx * dx + dy * dy
    t = 0.0 if length2 == 0 else max(0.0, min(1.0, ((p[0] - ax) * dx + (p[1] - ay) * dy) / length2))
    return math.dist(p, (ax + t * dx, ay + t * dy))


def _meets_boundary(zone: LocalZone, a: Point, b: Point) -> bool:
    ring = zone.polygon
    return any(segments_meet(a, b, c, d) for c, d in zip(ring, ring[1:] + ring[:1], strict=True))


def point_problem(zones: Sequence[LocalZone], p: Point) -> str | None:
    """Why a vehicle may not be at p (e.g. "inside exclusion circle geofence[1]"), or None."""
    for z in zones:
        if z.inclusion and not inside(z, p):
            return f"outside {z.what}"
        if not z.inclusion and inside(z, p):
            return f"inside {z.what}"
    return None


def leg_problem(zones: Sequence[LocalZone], a: Point, b: Point) -> str | None:
    """Why the straight leg a→b breaks the fence (crosses an exclusion zone, leaves an inclusion zone), or None."""
    for p in (a, b):
        why = point_problem(zones, p)
        if why is not None:
            return f"one end is {why}"
    for z in zones:
        if z.center is not None:
            # an inclusion circle is convex: both ends inside keep the leg inside
            if not z.inclusion and _distance_to_segment(z.center, a, b) <= z.radius:
                return f"crosses {z.what}"
        elif _meets_boundary(z, a, b):
            return f"{'leaves' if z.inclusion else 'crosses'} {z.what}"
    return None
