"""Simple point-mass kinematics on a flat-earth approximation around each position.

Distances of a few kilometres are all a mission needs; the equirectangular projection
on WGS84's equatorial radius is exact enough there and is cheap.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

EARTH_RADIUS_M = 6378137.0


@dataclass(frozen=True, kw_only=True)
class Position:
    """A geodetic position; `alt` is metres above home (relative altitude)."""

    lat: float
    lon: float
    alt: float = 0.0


def offset(lat: float, lon: float, east_m: float, north_m: float) -> tuple[float, float]:
    """Lat/lon of the point `east_m`, `north_m` metres from (lat, lon)."""
    dlat = math.degrees(north_m / EARTH_RADIUS_M)
    dlon = math.degrees(east_m / (EARTH_RADIUS_M * math.cos(math.radians(lat))))
    return lat + dlat, lon + dlon


def east_north(a: Position, b: Position) -> tuple[float, float]:
    """Metres east and north from `a` to `b`."""
    north = math.radians(b.lat - a.lat) * EARTH_RADIUS_M
    east = math.radians(b.lon - a.lon) * EARTH_RADIUS_M * math.cos(math.radians((a.lat + b.lat) / 2))
    return east, north


def horizontal_distance(a: Position, b: Position) -> float:
    """Metres between `a` and `b`, ignoring altitude."""
    e, n = east_north(a, b)
    return math.hypot(e, n)


@dataclass(frozen=True, kw_only=True)
class Motion:
    """Result of one step: new position, velocity (m/s, NED) and heading (degrees)."""

    position: Position
    vn: float
    ve: float
    vd: float
    heading: float | None
    arrived: bool


def step_towards(
    pos: Position,
    target: Position,
    *,
    dt: float,
    speed: float,
    climb_rate: float,
    sink_rate: float,
    stop_short_m: float = 0.0,
) -> Motion:
    """Move `pos` towards `target` for `dt` seconds, landing exactly on it when in reach.

    `stop_short_m` ends the horizontal motion that many metres before the target (a
    blocked way). Horizontal and vertical motion run at the same time.
    """
    e, n = east_north(pos, target)
    dist = math.hypot(e, n)
    goal = max(0.0, dist - stop_short_m)
    move = min(goal, max(0.0, speed) * dt) if dt > 0 else 0.0
    if dist > 1e-9 and move > 0:
        lat, lon = offset(pos.lat, pos.lon, e * move / dist, n * move / dist)
        if stop_short_m == 0.0 and move >= dist - 1e-6:
            lat, lon = target.lat, target.lon
    else:
        lat, lon = pos.lat, pos.lon
    dz = target.alt - pos.alt
    rate = climb_rate if dz > 0 else sink_rate
    dz_move = math.copysign(min(abs(dz), rate * dt), dz) if dt > 0 else 0.0
    alt = target.alt if abs(dz_move - dz) < 1e-9 else pos.alt + dz_move
    heading = math.degrees(math.atan2(e, n)) % 360.0 if move > 0 else None
    vn = (n * move / dist / dt) if dist > 1e-9 and dt > 0 else 0.0
    ve = (e * move / dist / dt) if dist > 1e-9 and dt > 0 else 0.0
    vd = -dz_move / dt if dt > 0 else 0.0
    remaining = goal - move
    arrived = remaining <= 1e-6 and abs(target.alt - alt) < 1e-6
    return Motion(position=Position(lat=lat, lon=lon, alt=alt), vn=vn, ve=ve, vd=vd, heading=heading, arrived=arrived)
