"""The re-split of a lost vehicle's piece: the part of the piece its flown lanes' photos did not cover, cut by
time (`TimeSplit`) among the vehicles still carrying the service, each band flown as its own pattern.

Pure geometry on shapely, in the survey's lane frame: the remaining area is the piece less the footprints of
the lanes flown (each lane's photos end to end), less slivers thinner than `SLIVER` (a hole's margin, the
flown strip's edge) that the photos around them already cover.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

from shapely.geometry import LineString, Polygon, box
from shapely.geometry.base import BaseGeometry
from shapely.ops import unary_union

from missions.survey.camera import lane_spacing, photo_distance
from missions.survey.geometry import region, to_lane_frame
from missions.survey.lanes import Pattern, band_rows, pattern
from missions.survey.pieces import Flyer, Layout
from missions.survey.timesplit import TimeSplit

SLIVER = 1.0  # metres: parts of the remaining area thinner than this are left (the flown photos overlap them)

Segment = tuple[tuple[float, float], tuple[float, float]]  # a lane, [east, north] start and end


@dataclass(frozen=True, kw_only=True)
class ResplitBand:
    """One vehicle's share of what is left: its band across the sweep (lane frame) and the pattern over it."""

    vehicle: str
    y0: float
    y1: float
    pattern: Pattern


@dataclass(frozen=True, kw_only=True)
class Resplit:
    """What is left of a piece after its lanes flown, and its cut among the vehicles left."""

    remaining: BaseGeometry  # lane frame; empty when the flown lanes covered the piece
    bands: tuple[ResplitBand, ...]
    seconds: float  # wall seconds the re-split took


def flown_swath(lanes: Sequence[Segment], flyer: Flyer, heading: float) -> BaseGeometry:
    """The ground the flown lanes' photos cover (lane frame): each lane stretched by half a photo's length at
    both ends and widened to the footprint across."""
    parts = []
    for a, b in lanes:
        line = to_lane_frame(LineString([a, b]), heading)
        x0, y0, x1, y1 = line.bounds
        y = (y0 + y1) / 2
        half_along, half_across = flyer.footprint.along / 2, flyer.footprint.across / 2
        parts.append(box(x0 - half_along, y - half_across, x1 + half_along, y + half_across))
    return unary_union(parts) if parts else Polygon()


def resplit(layout: Layout, piece: int, lost: str, flown: Sequence[Segment], flyers: Sequence[Flyer]) -> Resplit:
    """Piece `piece` of `layout`, flown by `lost` along the lanes `flown` before it was lost, less what those
    lanes covered, cut by time among `flyers` (the vehicles left that carry the service, `start` where each
    is now)."""
    began = time.perf_counter()
    survey = layout.survey
    shape = to_lane_frame(region(layout.area), survey.angle)
    holes = unary_union([Polygon(h) for h in shape.interiors]) if shape.interiors else None
    p = next(x for x in layout.pieces if x.index == piece)
    part = shape.intersection(box(shape.bounds[0] - 1, p.y0, shape.bounds[2] + 1, p.y1))
    left = part.difference(flown_swath(flown, layout.flyer(lost), survey.angle))
    # an opening drops the slivers; intersected back so that nothing outside what was left comes in
    left = left.buffer(-SLIVER / 2).buffer(SLIVER / 2).intersection(left) if not left.is_empty else left
    if left.is_empty or left.area <= 1e-6 or not flyers:
        return Resplit(remaining=left, bands=(), seconds=time.perf_counter() - began)
    bands = []
    for (y0, y1), f in TimeSplit(left, holes, survey, tuple(flyers)).best_bands():
        rows = band_rows(left, holes, y0, y1, lane_spacing(f.footprint, survey.side))
        if rows:
            trigger = photo_distance(f.footprint, survey.front)
            flight = pattern(rows, trigger, survey.turnaround, survey.angle)
            bands.append(ResplitBand(vehicle=f.name, y0=y0, y1=y1, pattern=flight))
    return Resplit(remaining=left, bands=tuple(bands), seconds=time.perf_counter() - began)
