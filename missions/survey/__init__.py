"""Areas to survey: their shapes on shapely (`geometry`), cameras' footprints (`camera`), lanes and photos
(`lanes`), the cut into pieces the planner schedules like tasks (`pieces`, `expand`), coverage (`coverage`)."""

from missions.survey.camera import footprint_from_optics, lane_spacing, photo_distance
from missions.survey.coverage import covered_fraction
from missions.survey.expand import expand_surveys
from missions.survey.geometry import area_problems, region
from missions.survey.lanes import Lane, Pattern, pattern
from missions.survey.pieces import Layout, PieceShape, layout_of

__all__ = [
    "Lane",
    "Layout",
    "Pattern",
    "PieceShape",
    "area_problems",
    "covered_fraction",
    "expand_surveys",
    "footprint_from_optics",
    "lane_spacing",
    "layout_of",
    "pattern",
    "photo_distance",
    "region",
]
