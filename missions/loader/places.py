"""Where things are: the map (points, roads, blocked roads), positions, geofence zones and rally points."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

from missions.loader.reader import MAX_ENTRIES, Reader, join, show, type_name
from missions.model import FenceZone, Map, Origin, RallyPoint, Road

EARTH_RADIUS = 6_378_137.0  # m, WGS-84, as vehicles.geo converts the local frame


def latlon(origin: Origin, east: float, north: float) -> tuple[float, float]:
    """Where vehicles.geo.to_latlon puts a point (flat earth around origin); the loader refuses the
    points it would put off the globe (latitude 223 degrees; any east offset at a pole)."""
    lat = origin.lat + math.degrees(north / EARTH_RADIUS)
    cos = math.cos(math.radians(origin.lat))
    lon = origin.lon + (math.degrees(east / (EARTH_RADIUS * cos)) if cos > 1e-9 else (math.inf if east else 0.0))
    return lat, lon


def local(origin: Origin, lat: float, lon: float) -> tuple[float, float]:
    """The inverse of `latlon`, as vehicles.geo.to_local: metres east and north of origin."""
    north = math.radians(lat - origin.lat) * EARTH_RADIUS
    east = math.radians(lon - origin.lon) * EARTH_RADIUS * math.cos(math.radians(origin.lat))
    return east, north


def read_map(rd: Reader, raw: Any, origin: Origin) -> Map:
    """The `map:` section: named points east/north of origin, roads between them, blocked roads."""
    d = rd.mapping(raw, "map")
    rd.keys(d, {"points", "roads", "blocked"}, "map")
    points: dict[str, tuple[float, float]] = {}
    most = rd.limits.offset_m
    for k, xy in rd.mapping(d.get("points"), "map.points").items():
        p = f"map.points.{k}"
        if not isinstance(xy, list) or len(xy) != 2:
            rd.err(p, f"expected [east, north] in metres, got {type_name(xy)} {show(xy)}")
            continue
        x = rd.number(xy[0], join(p, 0), minimum=-most, maximum=most, unit=" m (east of origin)")
        y = rd.number(xy[1], join(p, 1), minimum=-most, maximum=most, unit=" m (north of origin)")
        if x is not None and y is not None:
            lat, lon = latlon(origin, x, y)
            if not (-90 <= lat <= 90 and -180 <= lon <= 180):
                rd.err(
                    p,
                    f"[{x:g}, {y:g}] m from origin ({origin.lat:g}, {origin.lon:g}) is at latitude "
                    f"{lat:g}, longitude {lon:g}: beyond [-90, 90] / [-180, 180] degrees",
                )
        # named even when its position is wrong (the file is refused anyway): no "unknown point" cascade
        points[str(k)] = (x or 0.0, y or 0.0)
    roads = []
    raw_roads = d.get("roads") or []
    if not isinstance(raw_roads, list):
        rd.err("map.roads", f"expected a list of [point, point] or [point, point, length], got {type_name(raw_roads)}")
        raw_roads = []
    for i, r in enumerate(raw_roads):
        p = f"map.roads[{i}]"
        if not isinstance(r, list) or len(r) not in (2, 3):
            rd.err(p, f"expected [point, point] or [point, point, length], got {show(r)}")
            continue
        a, b = rd.point_ref(r[0], join(p, 0), points), rd.point_ref(r[1], join(p, 1), points)
        length = (
            rd.number(r[2], join(p, 2), positive=True, maximum=rd.limits.road_m, unit=" m") if len(r) == 3 else None
        )
        if a and b:
            roads.append(Road(a=a, b=b, length=length))
    blocked = []
    raw_blocked = d.get("blocked") or []
    if not isinstance(raw_blocked, list):
        rd.err("map.blocked", f"expected a list of [point, point], got {type_name(raw_blocked)}")
        raw_blocked = []
    road_pairs = {frozenset((r.a, r.b)) for r in roads}
    for i, r in enumerate(raw_blocked):
        p = f"map.blocked[{i}]"
        if not isinstance(r, list) or len(r) != 2:
            rd.err(p, f"expected [point, point], got {show(r)}")
            continue
        a, b = rd.point_ref(r[0], join(p, 0), points), rd.point_ref(r[1], join(p, 1), points)
        if a and b:
            if frozenset((a, b)) not in road_pairs:
                rd.err(p, f"no road between '{a}' and '{b}' to block")
            blocked.append((a, b))
    return Map(points=points, roads=tuple(roads), blocked=tuple(blocked))


def read_place(rd: Reader, x: Any, path: str, origin: Origin, mmap: Map) -> tuple[float, float] | None:
    """A position in degrees: [lat, lon], or the name of a map point."""
    if isinstance(x, str):
        name = rd.point_ref(x, path, mmap.points)
        return latlon(origin, *mmap.points[name]) if name is not None else None
    if not isinstance(x, list) or len(x) != 2:
        rd.err(path, f"expected [lat, lon] in degrees or a point of map.points, got {type_name(x)} {show(x)}")
        return None
    lat = rd.number(x[0], join(path, 0), minimum=-90, maximum=90, unit=" degrees (latitude)")
    lon = rd.number(x[1], join(path, 1), minimum=-180, maximum=180, unit=" degrees (longitude)")
    return None if lat is None or lon is None else (lat, lon)


def read_geofence(rd: Reader, raw: Any, path: str, origin: Origin, mmap: Map) -> tuple[FenceZone, ...]:
    """Inclusion and exclusion zones: {polygon: [...], inclusion: true|false} or {circle: {center, radius}, ...}."""
    out = []
    for i, zraw in enumerate(
        rd.listed(
            raw,
            path,
            "zones",
            "a list of zones, each {polygon: [[lat, lon], ...], "
            "inclusion: true} or {circle: {center: [lat, lon], radius: M}, "
            "inclusion: false}",
        )
    ):
        p = f"{path}[{i}]"
        z = rd.mapping(zraw, p, "a zone {polygon: [...]} or {circle: {...}} with inclusion: true|false")
        rd.keys(z, {"polygon", "circle", "inclusion"}, p)
        shapes = [k for k in ("polygon", "circle") if k in z]
        if len(shapes) != 1 and z:
            rd.err(
                p,
                "a zone is exactly one of 'polygon' or 'circle'"
                if shapes
                else "missing 'polygon' ([[lat, lon], ...]) or 'circle' ({center: [lat, lon], radius: M})",
            )
        inclusion = z.get("inclusion")
        if "inclusion" not in z and z:
            rd.err(p, "missing required key 'inclusion' (true: stay inside, false: keep out)")
        elif "inclusion" in z and not isinstance(inclusion, bool):
            rd.err(f"{p}.inclusion", f"expected true (stay inside) or false (keep out), got {show(inclusion)}")
            inclusion = None
        zone = (
            _polygon(rd, z["polygon"], f"{p}.polygon", origin, mmap)
            if shapes == ["polygon"]
            else _circle(rd, z["circle"], f"{p}.circle", origin, mmap)
            if shapes == ["circle"]
            else None
        )
        if zone is not None and isinstance(inclusion, bool):
            out.append(replace(zone, inclusion=inclusion))
    return tuple(out)


def _polygon(rd: Reader, raw: Any, path: str, origin: Origin, mmap: Map) -> FenceZone | None:
    if not isinstance(raw, list) or len(raw) < 3:
        rd.err(
            path,
            f"a polygon needs at least 3 vertices ([lat, lon] or point names), got "
            f"{len(raw) if isinstance(raw, list) else type_name(raw)}"
            f"{'' if isinstance(raw, list) else ' ' + show(raw)}",
        )
        return None
    if not rd.sized(raw, path, MAX_ENTRIES, "vertices"):
        return None
    vertices = [read_place(rd, x, join(path, j), origin, mmap) for j, x in enumerate(raw)]
    if any(v is None for v in vertices):
        return None
    ring = tuple(v for v in vertices if v is not None)
    # twice the area in degrees²: a polygon whose vertices lie on one line encloses nothing
    area = sum(a[0] * b[1] - b[0] * a[1] for a, b in zip(ring, ring[1:] + ring[:1], strict=True))
    if abs(area) < 1e-14:
        rd.err(path, "the polygon's vertices lie on one line: it encloses nothing")
        return None
    return FenceZone(inclusion=True, polygon=ring)


def _circle(rd: Reader, raw: Any, path: str, origin: Origin, mmap: Map) -> FenceZone | None:
    c = rd.mapping(raw, path, "{center: [lat, lon], radius: M}")
    rd.keys(c, {"center", "radius"}, path)
    for key in ("center", "radius"):
        if key not in c and c:
            rd.err(path, f"missing required key '{key}'")
    center = read_place(rd, c["center"], f"{path}.center", origin, mmap) if "center" in c else None
    radius = (
        rd.number(c["radius"], f"{path}.radius", positive=True, maximum=rd.limits.offset_m, unit=" m")
        if "radius" in c
        else None
    )
    return FenceZone(inclusion=True, center=center, radius=radius) if center and radius else None


def read_rally(rd: Reader, raw: Any, path: str, origin: Origin, mmap: Map) -> tuple[RallyPoint, ...]:
    """Rally points: [lat, lon, alt] or {at: POINT or [lat, lon], alt: M} (alt above home)."""
    out = []
    for i, r in enumerate(
        rd.listed(raw, path, "rally points", "a list of rally points, each [lat, lon, alt] or {at: POINT, alt: M}")
    ):
        p = f"{path}[{i}]"
        if isinstance(r, list) and len(r) == 3:
            at, alt_raw, alt_path = read_place(rd, r[:2], p, origin, mmap), r[2], join(p, 2)
        elif isinstance(r, dict):
            rd.keys(r, {"at", "alt"}, p)
            for key in ("at", "alt"):
                if key not in r:
                    rd.err(p, f"missing required key '{key}'")
            at = read_place(rd, r["at"], f"{p}.at", origin, mmap) if "at" in r else None
            alt_raw, alt_path = r.get("alt"), f"{p}.alt"
        else:
            rd.err(p, f"expected [lat, lon, alt] or {{at: POINT, alt: M}}, got {type_name(r)} {show(r)}")
            continue
        has_alt = isinstance(r, list) or "alt" in r
        alt = (
            rd.number(alt_raw, alt_path, minimum=0, maximum=rd.limits.altitude_max, unit=" m above home")
            if has_alt
            else None
        )
        if at is not None and alt is not None:
            out.append(RallyPoint(lat=at[0], lon=at[1], alt=alt))
    return tuple(out)
