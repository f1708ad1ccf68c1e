"""Lanes of one vehicle across a band of the area, and the pattern it flies over consecutive rows.

In the lane frame (`geometry.to_lane_frame`) lanes run along x. A band [y0, y1] is cut into rows no wider
than the vehicle's lane spacing; a row's lanes are the parts of the area inside the row's strip, each as
long as its strip's part (so a slanted edge is covered too), less where the centre line comes within
`HOLE_MARGIN` of a hole (a lane split by a hole becomes two). Holes are not flown over: between the two
lanes the vehicle follows the hole's boundary buffered by the margin, the shorter way round (shapely).
Each lane is stretched to a whole number of photo distances, centred, so a photo is taken at both of its
ends; a lane that ends at a hole is not stretched (that would reach over the hole) but triggers a little
more often, a whole number of times over its length. The vehicle turns `turnaround` metres past each row.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import cast

from shapely.geometry import LineString, MultiPolygon, Point, Polygon, box
from shapely.geometry.base import BaseGeometry
from shapely.ops import substring

from missions.survey.geometry import from_lane_frame_all

# x from, x to (lane frame); whether each end may be stretched past (False where it meets a hole's margin)
Span = tuple[float, float, bool, bool]
Detour = tuple[tuple[float, float], ...]  # lane-frame points flown between two lanes of a row, round a hole
Row = tuple[float, tuple[Span, ...], tuple[Detour, ...]]  # centre y, its lanes by x, the way between each two
HOLE_MARGIN = 3.0  # metres kept between a hole and the path round it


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
    kept = holes.buffer(HOLE_MARGIN) if holes is not None else None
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
            spans += _off_holes(a, b, y, kept)
        if spans:
            detours = tuple(_round_holes((p[1], y), (q[0], y), kept) for p, q in itertools.pairwise(spans))
            rows.append((y, tuple(spans), detours))
    return tuple(rows)


def _off_holes(a: float, b: float, y: float, kept: BaseGeometry | None) -> list[Span]:
    """The span [a, b] at y less where it comes within the margin of a hole (`kept`: holes so buffered)."""
    if kept is None or b - a <= 0:
        return [(a, b, True, True)]
    rest = LineString([(a, y), (b, y)]).difference(kept)
    parts = [g for g in getattr(rest, "geoms", [rest]) if isinstance(g, LineString) and g.length > 1e-6]
    if not parts:  # the whole span is within the margin: nothing of it is flown (a hole's photos cover it)
        return []
    out = []
    for g in parts:
        lo, hi = min(c[0] for c in g.coords), max(c[0] for c in g.coords)
        out.append((lo, hi, lo <= a + 1e-6, hi >= b - 1e-6))
    return sorted(out)


def _round_holes(p: tuple[float, float], q: tuple[float, float], kept: BaseGeometry | None) -> Detour:
    """The points flown from p to q (lane frame, p left of q) round every buffered hole between them."""
    if kept is None or not LineString([p, q]).intersects(kept):
        return ()
    inside = LineString([p, q]).intersection(kept)
    out: list[tuple[float, float]] = []
    for seg in sorted(_lines(inside), key=lambda g: g.bounds[0]):
        a, b = (seg.bounds[0], p[1]), (seg.bounds[2], p[1])
        mid = Point((a[0] + b[0]) / 2, p[1])
        blob = min(_polygons(kept), key=lambda g: g.distance(mid))
        out += _shorter_arc(blob.exterior, a, b)
    return tuple(out)


def way_round(p: tuple[float, float], q: tuple[float, float], kept: BaseGeometry | None) -> list[tuple[float, float]]:
    """The points to fly between p and q (any frame, any direction) so as to pass round every hole of
    `kept` (holes buffered by the margin) the segment would cross, each the shorter way; none if clear."""
    seg = LineString([p, q])
    if kept is None or seg.length <= 0 or not seg.intersects(kept):
        return []
    out: list[tuple[float, float]] = []
    for piece in sorted(_lines(seg.intersection(kept)), key=lambda g: seg.project(Point(g.coords[0]))):
        a, b = piece.coords[0], piece.coords[-1]
        if seg.project(Point(a)) > seg.project(Point(b)):
            a, b = b, a
        mid = Point((a[0] + b[0]) / 2, (a[1] + b[1]) / 2)
        blob = min(_polygons(kept), key=lambda g: g.distance(mid))
        out += _shorter_arc(blob.exterior, (a[0], a[1]), (b[0], b[1]))
    return [w for w in out if math.dist(w, p) > 1e-6 and math.dist(w, q) > 1e-6]


def _lines(g: BaseGeometry) -> list[LineString]:
    if isinstance(g, LineString):
        return [g] if g.length > 1e-9 else []
    return [x for x in getattr(g, "geoms", ()) if isinstance(x, LineString) and x.length > 1e-9]


def _shorter_arc(ring, a: tuple[float, float], b: tuple[float, float]) -> list[tuple[float, float]]:
    """The points of `ring` from a to b (both on it) the shorter way round."""
    ring = LineString(ring.coords)
    da, db, total = ring.project(Point(a)), ring.project(Point(b)), ring.length
    lo, hi = sorted((da, db))
    inner = list(substring(ring, lo, hi).coords)
    outer = list(substring(ring, hi, total).coords) + list(substring(ring, 0.0, lo).coords)[1:]
    outer = list(reversed(outer))  # from lo back round to hi
    arc = inner if hi - lo <= total - (hi - lo) else outer
    if da > db:
        arc = list(reversed(arc))
    return [a, *cast(list[tuple[float, float]], arc), b]  # shapely types coords as tuple[float, ...]: the ring is 2-D


def pattern(rows: tuple[Row, ...], trigger: float, turnaround: float, heading: float, flip: bool = False) -> Pattern:
    """The back-and-forth over `rows` (in their order): row j runs +x when j is even (odd with `flip`)."""
    spans: list[tuple[tuple[float, float], tuple[float, float], int, float]] = []  # lane frame
    path: list[tuple[float, float]] = []
    for j, (y, row, detours) in enumerate(rows):
        forward = (j % 2 == 0) != flip
        runs = [_stretched(sp, trigger) for sp in row]
        ways = list(detours)
        if not forward:
            runs = [(b, a, n, t) for a, b, n, t in reversed(runs)]
            ways = [tuple(reversed(w)) for w in reversed(ways)]
        sign = 1.0 if forward else -1.0
        path.append((runs[0][0] - sign * turnaround, y))
        for i, (a, b, n, t) in enumerate(runs):
            spans.append((_at(path, (a, y)), _at(path, (b, y)), n, t))
            if i < len(ways):  # round the hole, leaving its lane's end and the next one's start where they are
                nxt = (runs[i + 1][0], y)
                _go(path, [w for w in ways[i] if math.dist(w, nxt) > 1e-6])
        path.append((runs[-1][1] + sign * turnaround, y))
    # one rotation for every point (a point per call was most of a layout's time)
    turned = dict(zip(path, from_lane_frame_all(path, heading), strict=True))
    lanes = tuple(Lane(start=turned[a], end=turned[b], photos=n + 1, trigger=t) for a, b, n, t in spans)
    return Pattern(lanes=lanes, path=tuple(turned[p] for p in path))


def _at(path: list[tuple[float, float]], q: tuple[float, float]) -> tuple[float, float]:
    """Append q to the path unless the path is already there; the point the path is at."""
    _go(path, [q])
    return path[-1]


def _go(path: list[tuple[float, float]], points: list[tuple[float, float]]) -> None:
    """Append the points to the path, each unless it is where the path already is."""
    for q in points:
        if not path or math.dist(path[-1], q) > 1e-6:
            path.append(q)


def _stretched(span: Span, trigger: float) -> tuple[float, float, int, float]:
    """The span made a whole number n of photo distances, centred on it (or, where an end meets a hole,
    its photo distance shortened to a whole number over it instead); and n and the photo distance."""
    a, b, left, right = span
    n = max(0, math.ceil((b - a) / trigger - 1e-9))
    if not (left and right):
        return a, b, n, (b - a) / n if n else trigger
    extra = n * trigger - (b - a)
    return a - extra / 2, b + extra / 2, n, trigger
