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

import bisect
import itertools
import math
from dataclasses import dataclass
from functools import lru_cache

from shapely.geometry import LineString, Point, Polygon, box
from shapely.ops import unary_union

from missions.model import Area, Footprint, Mission, Survey
from missions.survey.camera import lane_spacing, photo_distance
from missions.survey.geometry import from_lane_frame, region, to_lane_frame
from missions.survey.lanes import Pattern, Row, band_rows, pattern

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
    """The layout of survey task `task` of the mission (worked out once per survey and fleet)."""
    t = mission.surveys[task]
    assert t.survey is not None
    return _layout(task, t.survey, mission.areas[t.survey.area], flyers_of(mission, t.survey))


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


class TimeSplit:
    """The cut of an area into one band per vehicle by time (see the module's docstring)."""

    SAMPLES = 240  # depths across the sweep at which the area's lane length is measured
    CALIBRATIONS = 2  # cuts on the estimated profile, each then scaled by the exact patterns
    MOVES = 24  # moves of one cut by one lane, at most, to even the bands out on the exact patterns

    def __init__(self, shape: Polygon, holes, survey: Survey, flyers: tuple[Flyer, ...]) -> None:
        self.shape, self.holes, self.survey, self.flyers = shape, holes, survey, flyers
        _, self.lo, _, self.hi = shape.bounds
        minx, maxx = shape.bounds[0] - 1, shape.bounds[2] + 1
        self.ys = [self.lo + (self.hi - self.lo) * i / self.SAMPLES for i in range(self.SAMPLES + 1)]
        chords = [shape.intersection(LineString([(minx, y), (maxx, y)])) for y in self.ys]
        lengths = [c.length for c in chords]
        # seconds a vehicle takes per metre of depth: its lanes' length over its spacing, plus a row's turn
        self.cum: dict[str, list[float]] = {}
        for f in flyers:
            s = lane_spacing(f.footprint, survey.side)
            turn = 2 * survey.turnaround + s + photo_distance(f.footprint, survey.front)
            rate = [(length + turn) / (s * f.speed) for length in lengths]
            acc = [0.0]
            for a, b, ya, yb in zip(rate, rate[1:], self.ys, self.ys[1:], strict=False):
                acc.append(acc[-1] + (a + b) / 2 * (yb - ya))
            self.cum[f.name] = acc
        self.profile = dict(self.cum)  # as measured, before any calibration
        self._finishes: dict[tuple[float, float, str], float] = {}
        self.from_lo = self._side_of_starts()
        # each vehicle's seconds to the nearer end of the row at each depth, turn included: where a band
        # starting there is entered (the nearest point of the band would be too kind to far bands)
        ends = []
        for y, line in zip(self.ys, chords, strict=True):
            if line.is_empty:
                ends.append(None)
                continue
            x0, _, x1, _ = line.bounds
            ends.append(((x0 - survey.turnaround, y), (x1 + survey.turnaround, y)))
        self.reach: dict[str, list[float]] = {}
        for f in flyers:
            if f.start is not None:
                p = to_lane_frame(Point(f.start), survey.angle)
                at = (p.x, p.y)
                near = [min(math.dist(at, c) for c in e) if e else None for e in ends]
                known = [d for d in near if d is not None]
                fill = min(known) if known else 0.0
                self.reach[f.name] = [(d if d is not None else fill) / f.speed for d in near]
        # slower vehicles take the bands nearer their starts, faster ones go further (best_bands tries others)
        self.order = sorted(flyers, key=lambda f: (f.speed, f.name))

    def _side_of_starts(self) -> bool:
        starts = [f.start for f in self.flyers if f.start is not None]
        if not starts:
            return True
        ys = [to_lane_frame(Point(p), self.survey.angle).y for p in starts]
        mean = sum(ys) / len(ys)
        return abs(mean - self.lo) <= abs(mean - self.hi)

    def _depth_at(self, name: str, y: float, seconds: float) -> float:
        """The y the vehicle reaches from y flying `seconds` of rows (towards hi when from_lo, else lo)."""
        cum, ys = self.cum[name], self.ys
        here = _interp(y, ys, cum)
        goal = here + seconds if self.from_lo else here - seconds
        if goal >= cum[-1]:
            return self.hi
        if goal <= 0.0:
            return self.lo
        return _interp(goal, cum, ys)

    def _transit(self, f: Flyer, y: float) -> float:
        """Seconds from the vehicle's start straight to the nearer end of the row at depth y (a band's way in)."""
        if f.name not in self.reach:
            return 0.0
        return _interp(y, self.ys, self.reach[f.name])

    def _reach(self, makespan: float) -> list[float]:
        """The cuts (from the start side) each vehicle in order reaches within `makespan`."""
        y = self.lo if self.from_lo else self.hi
        cuts = [y]
        for f in self.order:
            left = makespan - self._transit(f, y)
            y = self._depth_at(f.name, y, max(0.0, left)) if left > 0 else y
            cuts.append(y)
        return cuts

    def bands(self) -> list[tuple[tuple[float, float], Flyer]]:
        """(band, the vehicle it is sized for), across the sweep."""
        for _ in range(self.CALIBRATIONS):
            out = self._cut()
            # the depth profile is an estimate (slanted edges, stretched lanes): scale each vehicle's seconds
            # by what its exact pattern over its band took, and cut again
            for band, f in out:
                estimate = abs(
                    _interp(band[1], self.ys, self.cum[f.name]) - _interp(band[0], self.ys, self.cum[f.name])
                )
                exact = self._pattern_seconds(band, f)
                if estimate > 1e-6 and exact > 0:
                    factor = exact / estimate
                    self.cum[f.name] = [c * factor for c in self.cum[f.name]]
        return self._evened(self._cut())

    def best_bands(self) -> list[tuple[tuple[float, float], Flyer]]:
        """The bands of the vehicle order across the sweep (a few tried) whose last finish is soonest."""
        orders = {
            tuple(sorted(self.flyers, key=key))
            for key in (
                lambda f: (f.speed, f.name),
                lambda f: (-f.speed, f.name),
                lambda f: (f.speed * self._spacing(f), f.name),
                lambda f: (-f.speed * self._spacing(f), f.name),
            )
        }
        best = None
        for order in sorted(orders, key=lambda o: [f.name for f in o]):
            self.order = list(order)
            self.cum = dict(self.profile)
            bands = self.bands()
            worst = max(self._finish(b, f) for b, f in bands)
            if best is None or worst < best[0] - 1e-6:
                best = (worst, bands)
        assert best is not None
        return best[1]

    def _cut(self) -> list[tuple[tuple[float, float], Flyer]]:
        end = self.hi if self.from_lo else self.lo
        done = (lambda c: c >= end - 1e-6) if self.from_lo else (lambda c: c <= end + 1e-6)
        lo_t, hi_t = 0.0, max(self.cum[f.name][-1] + self._transit(f, self.lo) for f in self.flyers) * 2 + 1
        for _ in range(50):
            mid = (lo_t + hi_t) / 2
            if done(self._reach(mid)[-1]):
                hi_t = mid
            else:
                lo_t = mid
        cuts = self._snapped(self._reach(hi_t), end)
        out = []
        for (a, b), f in zip(itertools.pairwise(cuts), self.order, strict=False):
            if abs(b - a) > 1e-6:
                out.append(((min(a, b), max(a, b)), f))
        return sorted(out, key=lambda x: x[0][0])

    def _snapped(self, cuts: list[float], end: float) -> list[float]:
        """Each band made a whole number of its vehicle's lanes deep (the last takes what is left)."""
        sign = 1.0 if self.from_lo else -1.0
        out = [cuts[0]]
        for i, f in enumerate(self.order):
            if i == len(self.order) - 1:
                out.append(end)
                break
            s = lane_spacing(f.footprint, self.survey.side)
            depth = sign * (cuts[i + 1] - out[-1])
            y = out[-1] + sign * round(max(0.0, depth) / s) * s
            out.append(min(y, end) if self.from_lo else max(y, end))
        return out

    def _evened(self, bands: list[tuple[tuple[float, float], Flyer]]) -> list[tuple[tuple[float, float], Flyer]]:
        """Move a cut between neighbours by a lane of either while the later of their finishes comes sooner."""
        if len(bands) < 2:
            return bands
        finish = [self._finish(b, f) for b, f in bands]
        for _ in range(self.MOVES):
            worst = max(range(len(bands)), key=lambda i: finish[i])
            best = None
            for j in (worst - 1, worst + 1):
                if not 0 <= j < len(bands):
                    continue
                (a, b), f = bands[worst]
                rows = math.ceil((b - a) / self._spacing(f) - 1e-9)
                # a lane of either, or what makes the worst band one row fewer (its last row partly empty)
                for step in {self._spacing(f), self._spacing(bands[j][1]), (b - a) - (rows - 1) * self._spacing(f)}:
                    trial = self._shifted(bands, worst, j, step)
                    if trial is None:
                        continue
                    fw, fj = self._finish(*trial[worst]), self._finish(*trial[j])
                    if max(fw, fj) < finish[worst] - 1e-6 and (best is None or max(fw, fj) < best[0]):
                        best = (max(fw, fj), trial, j, fw, fj)
            if best is None:
                break
            _, bands, j, finish[worst], finish[j] = best
        return bands

    def _spacing(self, f: Flyer) -> float:
        return lane_spacing(f.footprint, self.survey.side)

    def _shifted(self, bands, i: int, j: int, step: float):
        """Band i `step` shallower, band j (its neighbour) that much deeper; None if i would empty."""
        (a, b), f = bands[i]
        if b - a <= step + 1e-6:
            return None
        out = list(bands)
        (c, d), g = bands[j]
        if j < i:
            out[i], out[j] = ((a + step, b), f), ((c, d + step), g)
        else:
            out[i], out[j] = ((a, b - step), f), ((c - step, d), g)
        return out

    def _finish(self, band: tuple[float, float], f: Flyer) -> float:
        """When the vehicle ends its band flown alone: straight to its nearest corner, then its exact pattern."""
        key = (round(band[0], 6), round(band[1], 6), f.name)
        if key not in self._finishes:
            self._finishes[key] = self._entry_seconds(band, f) + self._pattern_seconds(band, f)
        return self._finishes[key]

    def _pattern_seconds(self, band: tuple[float, float], f: Flyer) -> float:
        s = self.survey
        rows = band_rows(self.shape, self.holes, band[0], band[1], lane_spacing(f.footprint, s.side))
        return pattern(rows, photo_distance(f.footprint, s.front), s.turnaround, s.angle).length / f.speed

    def _entry_seconds(self, band: tuple[float, float], f: Flyer) -> float:
        """Seconds from the vehicle's start to the nearest of the corners its pattern over the band may start at."""
        if f.start is None:
            return 0.0
        s = self.survey
        rows = band_rows(self.shape, self.holes, band[0], band[1], lane_spacing(f.footprint, s.side))
        if not rows:
            return self._transit(f, band[0] if self.from_lo else band[1])
        at = to_lane_frame(Point(f.start), s.angle)
        corners = [
            (x, y)
            for y, spans, _ in (rows[0], rows[-1])
            for x in (spans[0][0] - s.turnaround, spans[-1][1] + s.turnaround)
        ]
        return min(math.dist((at.x, at.y), c) for c in corners) / f.speed


def _interp(x: float, xs: list[float], ys: list[float]) -> float:
    """ys at x, linear between the samples (xs increasing)."""
    i = bisect.bisect_right(xs, x) - 1
    i = max(0, min(i, len(xs) - 2))
    span = xs[i + 1] - xs[i]
    t = (x - xs[i]) / span if span > 0 else 0.0
    return ys[i] + t * (ys[i + 1] - ys[i])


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
