"""QGroundControl `.plan` files (JSON, fileType "Plan", mission version 2).

QGC keeps home out of the item list, as `plannedHomePosition`, and numbers items from 1
(`doJumpId`); on an ArduPilot vehicle home is item 0, so `PlanFile.mission_items()` puts it back.
Params that MAVLink would carry as NaN are `null` (QGC writes it for a waypoint's, take-off's or
landing's yaw); a plan for ArduPilot (`firmwareType` 3) reads its other nulls back as 0, which ArduPilot
takes (it refuses a NaN there). A Survey or other complex item is read as the simple items QGC stored
for it (`TransectStyleComplexItem.Items`), flattened in order.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from missions.model import FenceZone, RallyPoint
from vehicles.files.errors import ItemsFileError
from vehicles.files.qgc_survey import QgcSurvey, read_survey, survey_json
from vehicles.firmware.ardupilot import ARDUPILOT
from vehicles.items import GLOBAL_FRAMES, MissionItem

# QGroundControl flies a multirotor's mission at the plan's hoverSpeed, anything else at its cruiseSpeed.
MULTIROTOR_TYPES = frozenset(
    {
        mavlink.MAV_TYPE_QUADROTOR,
        mavlink.MAV_TYPE_COAXIAL,
        mavlink.MAV_TYPE_HELICOPTER,
        mavlink.MAV_TYPE_HEXAROTOR,
        mavlink.MAV_TYPE_OCTOROTOR,
        mavlink.MAV_TYPE_TRICOPTER,
        mavlink.MAV_TYPE_DODECAROTOR,
        mavlink.MAV_TYPE_DECAROTOR,
    }
)
QGC_CRUISE_SPEED, QGC_HOVER_SPEED = 15, 5  # what QGroundControl writes where it has no figure

# QGC's AltitudeMode values for the frames it knows (QGroundControlQmlGlobal::AltMode).
_ALT_MODE = {
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT: 1,
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: 1,
    mavlink.MAV_FRAME_GLOBAL: 2,
    mavlink.MAV_FRAME_GLOBAL_INT: 2,
    mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT: 4,
    mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT: 4,
}


@dataclass(frozen=True, kw_only=True)
class PlanFile:
    """What a `.plan` file holds for one vehicle: home and the items after it."""

    items: tuple[MissionItem, ...]  # numbered from 1 (QGC's doJumpId); home is not among them
    home: tuple[float, float, float] | None  # lat, lon, alt (AMSL m)
    vehicle_type: int = mavlink.MAV_TYPE_QUADROTOR
    firmware_type: int = mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
    cruise_speed: float | None = None
    hover_speed: float | None = None
    geofence: tuple[FenceZone, ...] = ()  # QGC's geoFence: polygons and circles
    rally: tuple[RallyPoint, ...] = ()  # QGC's rallyPoints (alt above home)
    paths: tuple[str, ...] = ()  # read from a file: each item's JSON key path in it, for messages
    surveys: tuple[QgcSurvey, ...] = ()  # stretches of the items written (and read) as QGC's survey item

    @property
    def multirotor(self) -> bool:
        return self.vehicle_type in MULTIROTOR_TYPES

    @property
    def speed(self) -> float | None:
        """The speed the vehicle flies the mission at: hoverSpeed for a multirotor, else cruiseSpeed."""
        return self.hover_speed if self.multirotor else self.cruise_speed

    @classmethod
    def from_mission_items(cls, items: Sequence[MissionItem], *, speed: float | None = None, **kw) -> PlanFile:
        """Split ArduPilot-style items (home at seq 0) into home and the rest; `speed` (m/s) goes where
        QGroundControl reads it for the vehicle type: hoverSpeed for a multirotor, cruiseSpeed otherwise."""
        if speed is not None:
            multirotor = kw.get("vehicle_type", mavlink.MAV_TYPE_QUADROTOR) in MULTIROTOR_TYPES
            kw.setdefault("hover_speed" if multirotor else "cruise_speed", speed)
        if not items:
            return cls(items=(), home=None, **kw)
        home, rest = items[0], items[1:]
        return cls(items=tuple(rest), home=(home.x, home.y, home.z), **kw)

    def mission_items(self) -> tuple[MissionItem, ...]:
        """Items as uploaded to ArduPilot: home at seq 0 (global frame), then the rest; for ArduPilot
        (`firmwareType` 3) no NaN where it refuses one."""
        lat, lon, alt = self.home if self.home is not None else (0.0, 0.0, 0.0)
        home = MissionItem(
            seq=0,
            command=mavlink.MAV_CMD_NAV_WAYPOINT,
            frame=mavlink.MAV_FRAME_GLOBAL,
            param1=0.0,
            param2=0.0,
            param3=0.0,
            param4=0.0,
            x=lat,
            y=lon,
            z=alt,
        )
        items = (home, *(it.with_seq(i) for i, it in enumerate(self.items, start=1)))
        if self.firmware_type == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA:
            return tuple(ARDUPILOT.on_wire(it) for it in items)  # 0 where ArduPilot refuses NaN
        return items


def _json_number(value: float | None) -> float | None:
    return None if value is None or (isinstance(value, float) and math.isnan(value)) else value


def _item_json(it: MissionItem, jump_id: int) -> dict[str, Any]:
    out: dict[str, Any] = {
        "autoContinue": bool(it.autocontinue),
        "command": it.command,
        "doJumpId": jump_id,
        "frame": it.frame,
        "params": [_json_number(p) for p in (it.param1, it.param2, it.param3, it.param4, it.x, it.y, it.z)],
        "type": "SimpleItem",
    }
    if it.frame in GLOBAL_FRAMES:
        out.update({"AMSLAltAboveTerrain": None, "Altitude": it.z, "AltitudeMode": _ALT_MODE.get(it.frame, 1)})
    return out


def dumps_plan(plan: PlanFile) -> str:
    """The JSON text of a `.plan` file."""
    simple = [_item_json(it, i) for i, it in enumerate(plan.items, start=1)]
    items: list[dict[str, Any]] = []
    i = 1
    for s in sorted(plan.surveys, key=lambda s: s.first):  # a survey's stretch becomes one complex item
        items += simple[i - 1 : s.first - 1]
        items.append(survey_json(s, simple[s.first - 1 : s.last]))
        i = s.last + 1
    items += simple[i - 1 :]
    mission: dict[str, Any] = {
        "cruiseSpeed": plan.cruise_speed if plan.cruise_speed is not None else QGC_CRUISE_SPEED,
        "firmwareType": plan.firmware_type,
        "globalPlanAltitudeMode": 1,
        "hoverSpeed": plan.hover_speed if plan.hover_speed is not None else QGC_HOVER_SPEED,
        "items": items,
        "plannedHomePosition": list(plan.home) if plan.home is not None else [0, 0, 0],
        "vehicleType": plan.vehicle_type,
        "version": 2,
    }
    circles = [
        {"circle": {"center": list(z.center), "radius": z.radius}, "inclusion": z.inclusion, "version": 1}
        for z in plan.geofence
        if z.center is not None
    ]
    polygons = [
        {"inclusion": z.inclusion, "polygon": [list(v) for v in z.polygon], "version": 1}
        for z in plan.geofence
        if z.center is None
    ]
    doc = {
        "fileType": "Plan",
        "geoFence": {"circles": circles, "polygons": polygons, "version": 2},
        "groundStation": "QGroundControl",
        "mission": mission,
        "rallyPoints": {"points": [[p.lat, p.lon, p.alt] for p in plan.rally], "version": 2},
        "version": 1,
    }
    return json.dumps(doc, indent=4, allow_nan=False) + "\n"


def _need(obj: Any, key: str, kind: type | tuple[type, ...], source: str, where: str) -> Any:
    if not isinstance(obj, dict) or key not in obj:
        raise ItemsFileError(source, f"{where}: missing key {key!r}")
    value = obj[key]
    if not isinstance(value, kind) or (kind is int and isinstance(value, bool)):
        raise ItemsFileError(
            source, f"{where}.{key}: expected {getattr(kind, '__name__', 'a number')}, got {type(value).__name__}"
        )
    return value


def _param(value: Any, source: str, where: str) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ItemsFileError(source, f"{where}: expected a number or null, got {value!r}")
    return float(value)


def loads_plan(text: str, source: str = "<plan>") -> PlanFile:
    """A PlanFile from `.plan` JSON; ItemsFileError names the key that is wrong."""
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as e:
        raise ItemsFileError(source, f"not JSON: {e.msg}", e.lineno) from None
    if not isinstance(doc, dict) or doc.get("fileType") != "Plan":
        raise ItemsFileError(source, 'expected a QGroundControl plan ("fileType": "Plan")')
    mission = _need(doc, "mission", dict, source, "plan")
    raw_items = _need(mission, "items", list, source, "mission")
    home_raw = mission.get("plannedHomePosition")
    home: tuple[float, float, float] | None = None
    if home_raw is not None:
        if not (isinstance(home_raw, list) and len(home_raw) == 3):
            raise ItemsFileError(source, "mission.plannedHomePosition: expected [lat, lon, alt]")
        h = [_param(v, source, "mission.plannedHomePosition") for v in home_raw]
        lat, lon, alt = (0.0 if v is None else v for v in h)
        home = (lat, lon, alt)
    items: list[MissionItem] = []
    paths: list[str] = []
    surveys: list[QgcSurvey] = []
    for i, raw in enumerate(raw_items):
        first = len(items) + 1
        for where, simple in _simple_items(raw, f"mission.items[{i}]", source):
            items.append(_simple_item(simple, len(items) + 1, where, source))
            paths.append(where)
        if raw.get("type") == "ComplexItem":
            s = read_survey(raw, first, len(items) + 1 - first, source, f"mission.items[{i}]")
            surveys += [s] if s is not None else []
    return PlanFile(
        items=tuple(items),
        paths=tuple(paths),
        surveys=tuple(surveys),
        home=home,
        geofence=_fence(doc, source),
        rally=_rally(doc, source),
        vehicle_type=_optional(mission, "vehicleType", int, mavlink.MAV_TYPE_QUADROTOR, source),
        firmware_type=_optional(mission, "firmwareType", int, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, source),
        cruise_speed=_optional(mission, "cruiseSpeed", (int, float), None, source),
        hover_speed=_optional(mission, "hoverSpeed", (int, float), None, source),
    )


def _optional(mission: dict[str, Any], key: str, kind: type | tuple[type, ...], default: Any, source: str) -> Any:
    """mission[key] if it is there (and of its kind), else the default."""
    return default if mission.get(key) is None else _need(mission, key, kind, source, "mission")


def _simple_items(raw: Any, where: str, source: str) -> list[tuple[str, Any]]:
    """(key path, SimpleItem) of one entry of mission.items: itself, or the items QGC stored for a Survey,
    Corridor Scan or other transect-style complex item."""
    kind = _need(raw, "type", str, source, where)
    if kind == "SimpleItem":
        return [(where, raw)]
    if kind != "ComplexItem":
        raise ItemsFileError(source, f"{where}.type: expected SimpleItem or ComplexItem, got {kind!r}")
    complex_type = raw.get("complexItemType", "?")
    transect = raw.get("TransectStyleComplexItem")
    if not isinstance(transect, dict) or "Items" not in transect:
        raise ItemsFileError(
            source,
            f"{where}: a {complex_type!r} complex item with no stored items (TransectStyleComplexItem.Items); "
            "only Survey, Corridor Scan and other transect-style items keep their items in the file",
        )
    inner = _need(transect, "Items", list, source, f"{where}.TransectStyleComplexItem")
    out = []
    for j, item in enumerate(inner):
        path = f"{where}.TransectStyleComplexItem.Items[{j}]"
        if _need(item, "type", str, source, path) != "SimpleItem":
            raise ItemsFileError(source, f"{path}.type: expected SimpleItem, got {item['type']!r}")
        out.append((path, item))
    return out


def _simple_item(raw: Any, seq: int, where: str, source: str) -> MissionItem:
    params = _need(raw, "params", list, source, where)
    if len(params) != 7:
        raise ItemsFileError(source, f"{where}.params: expected 7 values, got {len(params)}")
    p = [_param(v, source, f"{where}.params[{j}]") for j, v in enumerate(params)]
    return MissionItem(
        seq=seq,
        command=_need(raw, "command", int, source, where),
        frame=_need(raw, "frame", int, source, where),
        autocontinue=int(bool(raw.get("autoContinue", True))),
        param1=p[0],
        param2=p[1],
        param3=p[2],
        param4=p[3],
        x=p[4] or 0.0,
        y=p[5] or 0.0,
        z=p[6] or 0.0,
    )


def _numbers(raw: Any, n: int, source: str, where: str) -> list[float]:
    if not (isinstance(raw, list) and len(raw) == n):
        raise ItemsFileError(source, f"{where}: expected {n} numbers, got {raw!r}"[:200])
    out = [_param(v, source, where) for v in raw]
    if None in out:
        raise ItemsFileError(source, f"{where}: expected {n} numbers, got null")
    return [float(v) for v in out if v is not None]


def _pair(xs: list[float]) -> tuple[float, float]:
    """A (lat, lon) vertex of the two numbers `_numbers` checked."""
    x, y = xs
    return x, y


def _fence(doc: dict[str, Any], source: str) -> tuple[FenceZone, ...]:
    """The geoFence's polygons and circles (absent: none)."""
    fence = doc.get("geoFence") or {}
    if not isinstance(fence, dict):
        raise ItemsFileError(source, "geoFence: expected an object")
    out = []
    for i, raw in enumerate(fence.get("polygons") or []):
        where = f"geoFence.polygons[{i}]"
        ring = _need(raw, "polygon", list, source, where)
        vertices = tuple(_pair(_numbers(v, 2, source, f"{where}.polygon[{j}]")) for j, v in enumerate(ring))
        out.append(FenceZone(inclusion=bool(raw.get("inclusion", True)), polygon=vertices))
    for i, raw in enumerate(fence.get("circles") or []):
        where = f"geoFence.circles[{i}]"
        circle = _need(raw, "circle", dict, source, where)
        lat, lon = _numbers(
            _need(circle, "center", list, source, f"{where}.circle"), 2, source, f"{where}.circle.center"
        )
        radius = _numbers([_need(circle, "radius", (int, float), source, f"{where}.circle")], 1, source, where)[0]
        out.append(FenceZone(inclusion=bool(raw.get("inclusion", True)), center=(lat, lon), radius=radius))
    return tuple(out)


def _rally(doc: dict[str, Any], source: str) -> tuple[RallyPoint, ...]:
    rally = doc.get("rallyPoints") or {}
    points = rally.get("points") or [] if isinstance(rally, dict) else []
    return tuple(
        RallyPoint(**dict(zip(("lat", "lon", "alt"), _numbers(p, 3, source, f"rallyPoints.points[{i}]"), strict=True)))
        for i, p in enumerate(points)
    )


def write_plan(path: str | os.PathLike, plan: PlanFile) -> Path:
    """Write a `.plan` file; returns its path."""
    p = Path(path)
    try:
        p.write_text(dumps_plan(plan), encoding="utf-8")
    except OSError as e:
        raise ItemsFileError(str(p), f"cannot write: {e.strerror}") from None
    return p


def read_plan(path: str | os.PathLike) -> PlanFile:
    """Read a `.plan` file."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise ItemsFileError(str(p), f"cannot read: {getattr(e, 'strerror', None) or e}") from None
    return loads_plan(text, str(p))
