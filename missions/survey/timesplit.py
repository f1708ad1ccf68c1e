"""Split by time, not area: a survey's area cut into one band across the sweep per vehicle that can fly it,
each as long in that vehicle's own seconds as its share (see `missions.survey.pieces`).

For a makespan T each vehicle in turn gets the band it can fly in T less its transit to it; the least T
whose bands reach across the area (bisection, as the bench's lower bound shares the area) gives the cuts,
each then snapped to a whole number of its vehicle's lanes and evened out on the exact patterns.
"""

from __future__ import annotations

import bisect
import itertools
import math
from typing import TYPE_CHECKING

from shapely.geometry import LineString, Point, Polygon

from missions.model import Survey
from missions.survey.camera import lane_spacing, photo_distance
from missions.survey.geometry import to_lane_frame
from missions.survey.lanes import band_rows, pattern

if TYPE_CHECKING:
    from missions.survey.pieces import Flyer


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
        ends: list[tuple[tuple[float, float], tuple[float, float]] | None] = []  # None: the row misses the area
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
