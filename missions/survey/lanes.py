"""Lanes of one vehicle across a band of the area, and the pattern it flies over consecutive rows.

In the lane frame (`geometry.to_lane_frame`) lanes run along x. A band [y0, y1] is cut into rows no wider
than the vehicle's lane spacing; a row's lanes are the parts of the area inside the row's strip, each as
long as its strip's part (so a slanted edge is covered too), less where the centre line crosses a hole
(a lane split by a hole becomes two). Each lane is stretched to a whole number of photo distances,
centred, so a photo is taken at both of its ends; the vehicle turns `turnaround` metres past each row.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from shapely.geometry import LineString, MultiPolygon, Polygon, box
from shapely.geometry.base import BaseGeometry

from missions.survey.geometry import from_lane_frame

Span = tuple[float, float]  # x from, x to, in the lane frame
Row = tuple[float, tuple[Span, ...]]  # the row's centre y and its lanes, by x


@dataclass(frozen=True, kw_only=True)
class Lane:
    """A straight run with the camera triggering every `trigger` metres: from `start` to `end` (E/N)."""

    start: tuple[float, float]
    end: tuple[float, float]
    photos: int  # photos taken on it, at both ends and every `trigger` metres between
    trigger: float


@dataclass(frozen=True, kw_only=True)
class Pattern:
    """What a vehicle flies over rows, in order: its lanes and every point of its path (E/N)."""

    lanes: tuple[Lane, ...]
    path: tuple[tuple[float, float], ...]

    @property
    def length(self) -> float:
        return LineString(self.path).length if len(self.path) > 1 else 0.0

    def photos(self) -> list[tuple[float, float, float, float]]:
        """(east, north, heading dx, heading dy) of every photo: where the lanes trigger."""
        out = []
        for lane in self.lanes:
            (xa, ya), (xb, yb) = lane.start, lane.end
            n = max(lane.photos - 1, 1)
            length = math.hypot(xb - xa, yb - ya)
            ux, uy = ((xb - xa) / length, (yb - ya) / length) if length else (1.0, 0.0)
            for k in range(lane.photos):
                out.append((xa + (xb - xa) * k / n, ya + (yb - ya) * k / n, ux, uy))
        return out


def _polygons(g: BaseGeometry) -> list[Polygon]:
    if isinstance(g, Polygon):
        return [g] if not g.is_empty else []
    if isinstance(g, MultiPolygon):
        return list(g.geoms)
    return [p for p in getattr(g, "geoms", ()) if isinstance(p, Polygon)]


def band_rows(area: Polygon, holes: BaseGeometry | None, y0: float, y1: float, spacing: float) -> tuple[Row, ...]:
    """The rows of a band [y0, y1] of `area` (lane frame) for a lane spacing: ceil(width / spacing) rows."""
    count = max(1, math.ceil((y1 - y0) / spacing - 1e-9))
    width = (y1 - y0) / count
    minx, _, maxx, _ = area.bounds
    rows = []
    for i in range(count):
        ya, yb = y0 + i * width, y0 + (i + 1) * width
        y = (ya + yb) / 2
        strip = area.intersection(box(minx - 1.0, ya, maxx + 1.0, yb))
        spans: list[Span] = []
        for part in sorted(_polygons(strip), key=lambda p: p.bounds[0]):
            if part.area <= 1e-6:
                continue
            a, b = part.bounds[0], part.bounds[2]
            spans += _off_holes(a, b, y, holes)
        if spans:
            rows.append((y, tuple(spans)))
    return tuple(rows)


def _off_holes(a: float, b: float, y: float, holes: BaseGeometry | None) -> list[Span]:
    """The span [a, b] at y less where it crosses a hole (all of it when it lies wholly over one)."""
    if holes is None or b - a <= 0:
        return [(a, b)]
    rest = LineString([(a, y), (b, y)]).difference(holes)
    parts = [g for g in getattr(rest, "geoms", [rest]) if isinstance(g, LineString) and g.length > 1e-6]
    if not parts:
        return [(a, b)]
    return sorted((min(c[0] for c in g.coords), max(c[0] for c in g.coords)) for g in parts)


def pattern(rows: tuple[Row, ...], trigger: float, turnaround: float, heading: float, flip: bool = False) -> Pattern:
    """The back-and-forth over `rows` (in their order): row j runs +x when j is even (odd with `flip`)."""
    lanes: list[Lane] = []
    path: list[tuple[float, float]] = []
    for j, (y, spans) in enumerate(rows):
        forward = (j % 2 == 0) != flip
        runs = [_stretched(a, b, trigger) for a, b in spans]
        if not forward:
            runs = [(b, a, n) for a, b, n in reversed(runs)]
        sign = 1.0 if forward else -1.0
        path.append(from_lane_frame(runs[0][0] - sign * turnaround, y, heading))
        for a, b, n in runs:
            start, end = from_lane_frame(a, y, heading), from_lane_frame(b, y, heading)
            path += [start, end]
            lanes.append(Lane(start=start, end=end, photos=n + 1, trigger=trigger))
        path.append(from_lane_frame(runs[-1][1] + sign * turnaround, y, heading))
    return Pattern(lanes=tuple(lanes), path=tuple(path))


def _stretched(a: float, b: float, trigger: float) -> tuple[float, float, int]:
    """The span made a whole number n of photo distances, centred on it; and n."""
    n = max(0, math.ceil((b - a) / trigger - 1e-9))
    extra = n * trigger - (b - a)
    return a - extra / 2, b + extra / 2, n
