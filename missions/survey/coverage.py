"""How much of an area the photos cover: the union of their footprints (shapely), over the area less holes."""

from __future__ import annotations

from collections.abc import Iterable

from shapely.geometry import Polygon
from shapely.ops import unary_union

from missions.model import Area, Footprint
from missions.survey.geometry import region


def footprint_polygon(photo: tuple[float, float, float, float], footprint: Footprint) -> Polygon:
    """The ground one photo covers: a rectangle `along` long in the flight direction (dx, dy), `across` wide."""
    x, y, dx, dy = photo
    a, c = footprint.along / 2, footprint.across / 2
    nx, ny = -dy, dx
    return Polygon(
        [
            (x + dx * a + nx * c, y + dy * a + ny * c),
            (x - dx * a + nx * c, y - dy * a + ny * c),
            (x - dx * a - nx * c, y - dy * a - ny * c),
            (x + dx * a - nx * c, y + dy * a - ny * c),
        ]
    )


def covered_fraction(area: Area, photos: Iterable[tuple[tuple[float, float, float, float], Footprint]]) -> float:
    """The share of the area less holes inside at least one photo's footprint (photo, its camera's footprint)."""
    target = region(area)
    shots = unary_union([footprint_polygon(p, f) for p, f in photos])
    return target.intersection(shots).area / target.area if target.area > 0 else 0.0
