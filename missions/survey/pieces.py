"""A survey's layout: its area cut into contiguous bands across the sweep (the pieces the planner schedules),
each vehicle's rows in each piece with its own lane spacing, and how long that vehicle takes to fly them.

Split by time, not area: unless the file sets `survey.pieces`, there is one band per vehicle that can fly
the survey, cut where the vehicles' time shares fall. For a makespan T each vehicle's band is as deep
across the sweep as it can fly, in its own seconds, in T less its transit to the band; the least T whose
bands reach across the area gives the cuts (bisection, as the bench's lower bound shares the area), each
then snapped to a whole number of its vehicle's lanes and evened out on the exact patterns. Every band is
still offered to every vehicle that can fly it; the solve decides. With `survey.pieces` the bands hold
equal shares of the area, none narrower than the widest lane spacing.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, replace
from functools import lru_cache

from shapely.geometry import Polygon, box
from shapely.ops import unary_union

from missions.model import Area, Footprint, Mission, Survey
from missions.survey.camera import lane_spacing, photo_distance
from missions.survey.geometry import from_lane_frame, region, to_lane_frame
from missions.survey.lanes import Pattern, Row, band_rows, pattern
from missions.survey.timesplit import TimeSplit

PIECES_PER_VEHICLE = 3
MAX_PIECES = 60
# a survey past these is surely a mistake (a footprint in mm, an area in degrees read as metres), and
# its lanes and photos would take minutes to lay out and cover
MAX_ROWS = 2_000  # rows of one vehicle over the whole area
MAX_PHOTOS = 100_000  # photos of one vehicle over the whole area


@dataclass(frozen=True, kw_only=True)
class Flyer:
    """A vehicle as a survey sees it: its name, footprint, speed and kind."""

    name: str
    footprint: Footprint
    speed: float
    kind: str
    start: tuple[float, float] | None = None  # E/N where it starts (the time split counts its transit)


@dataclass(frozen=True, kw_only=True)
class PieceShape:
    index: int  # from 1, in sweep order
    y0: float  # the band, lane frame
    y1: float
    point: tuple[float, float]  # E/N where the planner has the piece: where its own vehicle's pattern starts
    area: float  # m² to cover
    back: bool = False  # flown alone, its rows go from y1 to y0 (the end nearer its vehicle's start)
    flip: bool = False  # and its first lane runs -x


@dataclass(frozen=True, kw_only=True, eq=False)
class Layout:
    """One survey task's pieces, and per (piece, vehicle) its rows and the seconds it takes to fly them."""

    task: str
    survey: Survey
    area: Area
    flyers: tuple[Flyer, ...]
    pieces: tuple[PieceShape, ...]
    rows: dict[tuple[int, str], tuple[Row, ...]]
    seconds: dict[tuple[int, str], float]

    def flyer(self, name: str) -> Flyer:
        return next(f for f in self.flyers if f.name == name)

    def pattern(self, vehicle: str, pieces: list[int], flip: bool = False) -> Pattern:
        """What `vehicle` flies over the given pieces, their rows in sweep order as one back-and-forth."""
        f = self.flyer(vehicle)
        rows = tuple(r for k in sorted(pieces) for r in self.rows[(k, vehicle)])
        trigger = photo_distance(f.footprint, self.survey.front)
        return pattern(rows, trigger, self.survey.turnaround, self.survey.angle, flip)

    def whole_seconds(self, vehicle: str) -> float:
        """Seconds `vehicle` alone takes to fly the whole area as one pattern (its own lanes)."""
        f = self.flyer(vehicle)
        return self.pattern(vehicle, [p.index for p in self.pieces]).length / f.speed


def flyers_of(mission: Mission, survey: Survey) -> tuple[Flyer, ...]:
    """The vehicles that can fly a survey: they offer its service, know its footprint, and (rovers) may drive it."""
    area = mission.areas[survey.area]
    out = []
    for name, v in mission.vehicles.items():
        fp = v.sensors.get(survey.service)
        if v.services.get(survey.service, 0) > 0 and fp is not None and (v.kind != "rover" or area.ground):
            start = mission.map.points.get(v.start)
            out.append(Flyer(name=name, footprint=fp, speed=v.speed, kind=v.kind, start=start))
    return tuple(out)


def size_problems(area: Area, survey: Survey, flyers: tuple[Flyer, ...]) -> list[str]:
    """Why a vehicle's pattern over the area would be too big to lay out, if it would."""
    _, lo, _, hi = to_lane_frame(region(area), survey.angle).bounds
    out = []
    for f in flyers:
        rows = (hi - lo) / lane_spacing(f.footprint, survey.side)
        photos = region(area).area / (
            lane_spacing(f.footprint, survey.side) * photo_distance(f.footprint, survey.front)
        )
        if rows > MAX_ROWS or photos > MAX_PHOTOS:
            out.append(
                f"vehicle '{f.name}' would fly {rows:,.0f} lanes and take {photos:,.0f} photos over area "
                f"'{area.name}' with its {f.footprint.across:g} × {f.footprint.along:g} m footprint; a survey "
                f"has at most {MAX_ROWS:,} lanes and {MAX_PHOTOS:,} photos a vehicle (a wider footprint, or "
                f"a smaller area)"
            )
    return out


def layout_of(mission: Mission, task: str) -> Layout:
    """The layout of survey task `task` of the mission (worked out once per survey and fleet): once expanded,
    for the fleet its pieces were cut for (`Survey.fleet`), whatever vehicles the mission still has."""
    t = mission.surveys[task]
    assert t.survey is not None
    flyers = t.survey.fleet or flyers_of(mission, t.survey)
    return _layout(task, replace(t.survey, fleet=()), mission.areas[t.survey.area], flyers)


@lru_cache(maxsize=64)
def _layout(task: str, survey: Survey, area: Area, flyers: tuple[Flyer, ...]) -> Layout:
    shape = to_lane_frame(region(area), survey.angle)
    holes = unary_union([Polygon(h) for h in shape.interiors]) if shape.interiors else None
    if survey.pieces is not None:
        widest = max(lane_spacing(f.footprint, survey.side) for f in flyers)
        owned: list[tuple[tuple[float, float], Flyer | None]] = [
            (b, None) for b in _bands(shape, survey.pieces, widest)
        ]
    else:
        owned = list(TimeSplit(shape, holes, survey, flyers).best_bands())
    pieces, rows, seconds = [], {}, {}
    for k, ((y0, y1), owner) in enumerate(owned, start=1):
        part = shape.intersection(box(shape.bounds[0] - 1, y0, shape.bounds[2] + 1, y1))
        for f in flyers:
            rows[(k, f.name)] = band_rows(shape, holes, y0, y1, lane_spacing(f.footprint, survey.side))
            trigger = photo_distance(f.footprint, survey.front)
            seconds[(k, f.name)] = pattern(rows[(k, f.name)], trigger, survey.turnaround, survey.angle).length / f.speed
        back, flip, point = _entry(rows, k, owner or flyers[0], survey, part)
        pieces.append(PieceShape(index=k, y0=y0, y1=y1, point=point, area=part.area, back=back, flip=flip))
    return Layout(task=task, survey=survey, area=area, flyers=flyers, pieces=tuple(pieces), rows=rows, seconds=seconds)


def _entry(rows, k: int, f: Flyer, survey: Survey, part) -> tuple[bool, bool, tuple[float, float]]:
    """Which way the piece is flown alone (rows reversed?, first lane flipped?) and where that starts: the
    corner of its vehicle's pattern nearest that vehicle's start (its real way in)."""
    mine = rows[(k, f.name)]
    if not mine:
        c = part.centroid
        return False, False, from_lane_frame(c.x, c.y, survey.angle)
    trigger = photo_distance(f.footprint, survey.front)
    best = None
    for back in (False, True):
        for flip in (False, True):
            ordered = tuple(reversed(mine)) if back else mine
            start = pattern(ordered[:1], trigger, survey.turnaround, survey.angle, flip).path[0]
            d = math.dist(start, f.start) if f.start is not None else 0.0
            if best is None or d < best[0] - 1e-9:
                best = (d, back, flip, start)
    assert best is not None
    return best[1], best[2], best[3]


def _bands(shape: Polygon, wanted: int, widest: float) -> list[tuple[float, float]]:
    """[y0, y1] of bands of equal area across the sweep, as many as wanted but none narrower than `widest`."""
    _, lo, _, hi = shape.bounds
    count = max(1, min(wanted, MAX_PIECES, math.floor((hi - lo) / widest + 1e-9)))
    minx, maxx = shape.bounds[0] - 1, shape.bounds[2] + 1
    total = shape.area
    cuts = [lo]
    for k in range(1, count):
        a, b = cuts[-1] + widest, hi - (count - k) * widest
        target = total * k / count
        for _ in range(40):  # bisection on the area below y
            mid = (a + b) / 2
            if shape.intersection(box(minx, lo, maxx, mid)).area < target:
                a = mid
            else:
                b = mid
        cuts.append(max(cuts[-1] + widest, min((a + b) / 2, hi - (count - k) * widest)))
    cuts.append(hi)
    return list(itertools.pairwise(cuts))
