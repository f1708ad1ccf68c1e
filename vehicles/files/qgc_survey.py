"""QGroundControl's `survey` complex item (SurveyComplexItem, version 5): the polygon, a manual camera
(CameraCalc version 2: the footprint as lane spacing and trigger distance) and, in its
TransectStyleComplexItem (version 2), the simple items it flies, so QGC opens the stretch as a survey and
a reader that ignores complex items still has the items."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from vehicles.files.errors import ItemsFileError

MANUAL_CAMERA = "Manual (no camera specs)"  # QGC's CameraCalc name for a camera given by its footprint
DISTANCE_RELATIVE = 1  # CameraCalc DistanceMode: above home


@dataclass(frozen=True, kw_only=True)
class QgcSurvey:
    """A survey over items `first`..`last` (1-based, QGC's doJumpId) of a plan."""

    first: int
    last: int
    polygon: tuple[tuple[float, float], ...]  # lat, lon
    angle: float  # degrees clockwise from north, QGC's grid angle
    altitude: float  # metres above home (CameraCalc DistanceToSurface)
    spacing: float  # metres between lanes (AdjustedFootprintSide)
    trigger: float  # metres between photos (AdjustedFootprintFrontal)
    turnaround: float
    shots: int
    transects: tuple[tuple[float, float], ...] = ()  # lat, lon of each lane's ends (VisualTransectPoints)


def survey_json(s: QgcSurvey, items: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """The ComplexItem entry of mission.items for the survey, its simple items' JSON inside."""
    calc = {
        "AdjustedFootprintFrontal": s.trigger,
        "AdjustedFootprintSide": s.spacing,
        "CameraName": MANUAL_CAMERA,
        "DistanceMode": DISTANCE_RELATIVE,
        "DistanceToSurface": s.altitude,
        "version": 2,
    }
    transect = {
        "CameraCalc": calc,
        "CameraShots": s.shots,
        "CameraTriggerInTurnAround": False,
        "FollowTerrain": False,
        "HoverAndCapture": False,
        "Items": list(items),
        "Refly90Degrees": False,
        "TurnAroundDistance": s.turnaround,
        "VisualTransectPoints": [list(p) for p in s.transects],
        "version": 2,
    }
    return {
        "TransectStyleComplexItem": transect,
        "angle": s.angle,
        "complexItemType": "survey",
        "entryLocation": 0,
        "flyAlternateTransects": False,
        "polygon": [list(p) for p in s.polygon],
        "splitConcavePolygons": False,
        "type": "ComplexItem",
        "version": 5,
    }


def read_survey(raw: dict[str, Any], first: int, count: int, source: str, where: str) -> QgcSurvey | None:
    """The survey of a `survey` ComplexItem whose `count` flattened items start at `first`; None for another
    complex item, or a survey without camera figures (its items are read all the same); ItemsFileError for
    a survey whose polygon or figures are wrong."""
    if str(raw.get("complexItemType", "")).lower() != "survey":
        return None
    transect = raw.get("TransectStyleComplexItem") or {}
    calc = transect.get("CameraCalc")
    polygon = raw.get("polygon")
    if not isinstance(polygon, list) or len(polygon) < 3 or not all(_pair(p) for p in polygon):
        raise ItemsFileError(source, f"{where}.polygon: a survey needs 3 or more [lat, lon]")
    if not isinstance(calc, dict):
        return None
    figures = {}
    for k in ("AdjustedFootprintSide", "AdjustedFootprintFrontal", "DistanceToSurface"):
        v = calc.get(k)
        low = 0.0 if k == "DistanceToSurface" else 1e-9  # a rover's survey is at 0 m
        if isinstance(v, bool) or not isinstance(v, (int, float)) or v < low:
            raise ItemsFileError(source, f"{where}.TransectStyleComplexItem.CameraCalc.{k}: expected a number > 0")
        figures[k] = float(v)
    points = transect.get("VisualTransectPoints") or []
    return QgcSurvey(
        first=first,
        last=first + count - 1,
        polygon=tuple((float(a), float(b)) for a, b in polygon),
        angle=float(raw.get("angle", 0) or 0),
        altitude=figures["DistanceToSurface"],
        spacing=figures["AdjustedFootprintSide"],
        trigger=figures["AdjustedFootprintFrontal"],
        turnaround=float(transect.get("TurnAroundDistance", 0) or 0),
        shots=int(transect.get("CameraShots", 0) or 0),
        transects=tuple((float(a), float(b)) for a, b in points if _pair([a, b])),
    )


def _pair(p: Any) -> bool:
    return (
        isinstance(p, list)
        and len(p) >= 2
        and all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in p[:2])
    )
