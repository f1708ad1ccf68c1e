"""An area as a shapely polygon with its holes, what is wrong with a ring the file writes, and the frame
in which lanes run along x (rotated by the lane heading)."""

from __future__ import annotations

from collections.abc import Sequence

from shapely import affinity
from shapely.geometry import MultiPoint, Point, Polygon
from shapely.validation import explain_validity, make_valid

from missions.model import Area

Ring = Sequence[tuple[float, float]]
MIN_AREA = 1.0  # m²: a smaller area is a mistake (or points on one line)


def region(area: Area) -> Polygon:
    """The surface to cover: the outer ring less its holes."""
    return Polygon(area.polygon, [list(h) for h in area.holes])


def area_problems(polygon: Ring, holes: Sequence[Ring]) -> list[tuple[str, str]]:
    """(key below the area, message) for each thing wrong with the rings: too few vertices, a ring that
    crosses itself, no area, a hole not inside the polygon or overlapping another."""
    out: list[tuple[str, str]] = []
    shell = _ring("polygon", polygon, out)
    inner = [(f"holes[{i}]", _ring(f"holes[{i}]", h, out)) for i, h in enumerate(holes)]
    if shell is None:
        return out
    for key, h in inner:
        if h is None:
            continue
        if not shell.contains(h):
            out.append((key, "the hole is not inside the polygon (it must lie within it, apart from touching)"))
    kept = [h for _, h in inner if h is not None]
    for i, a in enumerate(kept):
        for b in kept[i + 1 :]:
            if a.intersection(b).area > 0:
                out.append(("holes", "two holes overlap; write them as one"))
    if not out and kept and Polygon(polygon, [list(h.exterior.coords) for h in kept]).area < MIN_AREA:
        out.append(("holes", "the holes cover the whole polygon: nothing is left to survey"))
    return out


def _ring(key: str, ring: Ring, out: list[tuple[str, str]]) -> Polygon | None:
    if len(ring) < 3:
        out.append((key, f"a ring needs at least 3 vertices, got {len(ring)}"))
        return None
    p = Polygon(ring)
    why = "" if p.is_valid else explain_validity(p)
    # a bow tie's signed halves cancel out: its area is that of the parts it makes, not of the ring
    if max(p.area, make_valid(p).area if why else 0.0) < MIN_AREA:
        out.append((key, f"the ring encloses no area ({p.area:g} m²): its vertices lie on one line or repeat"))
        return None
    if "Self-intersection" in why:
        out.append((key, f"the ring crosses itself ({why.replace('Self-intersection', 'near ')})"))
        return None
    if why:
        out.append((key, f"the ring is not a simple polygon ({why})"))
        return None
    return p


def to_lane_frame(geom, heading: float):
    """`geom` turned so that lanes of `heading` (degrees clockwise from north) run along +x."""
    return affinity.rotate(geom, heading - 90.0, origin=(0.0, 0.0))


def from_lane_frame(x: float, y: float, heading: float) -> tuple[float, float]:
    """A point of the lane frame back in metres east/north."""
    p = affinity.rotate(Point(x, y), 90.0 - heading, origin=(0.0, 0.0))
    return (p.x, p.y)


def from_lane_frame_all(points: Sequence[tuple[float, float]], heading: float) -> list[tuple[float, float]]:
    """Points of the lane frame back in metres east/north, all in one rotation."""
    if not points:
        return []
    turned = affinity.rotate(MultiPoint(list(points)), 90.0 - heading, origin=(0.0, 0.0))
    return [(p.x, p.y) for p in turned.geoms]
