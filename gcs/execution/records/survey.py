"""Records of a survey's progress: a lane flown, and each survey's lanes, photos and coverage as reported."""

from __future__ import annotations

from dataclasses import dataclass

from gcs.execution.records.base import Record


@dataclass(frozen=True, kw_only=True)
class SurveyLaneFlown(Record, kind="survey_lane"):
    """A vehicle reached the end of a survey lane (MISSION_ITEM_REACHED of the waypoint the camera goes off at)."""

    task: str
    vehicle: str
    lane: list[list[float]]  # [[east, north] start, [east, north] end]
    photos: int  # photos the vehicle reported on this lane
    flown: int  # lanes of the survey flown so far, by every vehicle
    lanes: int  # lanes of the survey in the plan being executed


@dataclass(frozen=True, kw_only=True)
class SurveyReported(Record, kind="survey"):
    """A survey as the vehicles reported it: lanes flown of the plan's, each photo, the coverage they give."""

    task: str
    flown: int
    lanes: int
    photos: dict[str, list[list[float]]]  # vehicle -> [lat, lon] of each photo it reported
    covered: float  # share of the area less holes inside the reported photos' footprints
