"""The mission's local frame (metres east/north of an origin) to WGS-84 latitude/longitude."""

from __future__ import annotations

import math

EARTH_RADIUS = 6_378_137.0  # WGS-84 equatorial radius, metres


def to_latlon(origin_lat: float, origin_lon: float, east: float, north: float) -> tuple[float, float]:
    """Latitude and longitude of a point `east`, `north` metres from the origin (flat-earth, < 0.1 % over 10 km)."""
    lat = origin_lat + math.degrees(north / EARTH_RADIUS)
    lon = origin_lon + math.degrees(east / (EARTH_RADIUS * math.cos(math.radians(origin_lat))))
    return lat, lon


def to_local(origin_lat: float, origin_lon: float, lat: float, lon: float) -> tuple[float, float]:
    """The inverse of `to_latlon`: metres east and north of the origin."""
    north = math.radians(lat - origin_lat) * EARTH_RADIUS
    east = math.radians(lon - origin_lon) * EARTH_RADIUS * math.cos(math.radians(origin_lat))
    return east, north
