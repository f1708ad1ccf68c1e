"""Mission items as an operator reads them: one row per item with the plan element it serves.

A located command shows its latitude, longitude and altitude; a command without a position shows what
MAVLink carries in those fields, its param5..7, after a `|` (e.g. DO_DIGICAM_CONTROL's shoot = 1).
"""

from __future__ import annotations

from collections.abc import Sequence

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from vehicles.items import MissionItem

FRAMES = {  # what the altitude is measured from, in a word
    mavlink.MAV_FRAME_GLOBAL: "amsl",
    mavlink.MAV_FRAME_GLOBAL_INT: "amsl",
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT: "rel",
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: "rel",
    mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT: "terr",
    mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT: "terr",
    mavlink.MAV_FRAME_MISSION: "mission",
    mavlink.MAV_FRAME_LOCAL_NED: "ned",
    mavlink.MAV_FRAME_LOCAL_ENU: "enu",
}


def located(it: MissionItem) -> bool:
    """Whether x, y, z are a latitude, a longitude and an altitude (else they are param5..7)."""
    return it.xy_scale == 1e7 and (it.x != 0.0 or it.y != 0.0)


def param(p: float | None) -> str:
    """A param as it reads: `-` for "not set" (NaN on the wire)."""
    return "-" if p is None else f"{p:g}"


def frame_name(frame: int) -> str:
    return FRAMES.get(frame, str(frame))


def format_items(items: Sequence[MissionItem], current: int | None = None) -> str:
    """A fixed-width table: seq, command, params, position, and the plan place/transition it serves."""
    rows = [("", "seq", "command", "params", "lat", "lon", "alt", "serves")]
    for it in items:
        params = " ".join(param(p) for p in (it.param1, it.param2, it.param3, it.param4))
        where = located(it)
        if it.xy_scale != 1e7 and (it.x or it.y or it.z):  # a command without a position: param5..7 are values
            params += " | " + " ".join(f"{v:g}" for v in (it.x, it.y, it.z))
        rows.append(
            (
                ">" if it.seq == current else "",
                str(it.seq),
                it.command_name.removeprefix("MAV_CMD_"),
                params,
                f"{it.x:.7f}" if where else "",
                f"{it.y:.7f}" if where else "",
                f"{it.z:g}" if where else "",
                it.ref or "",
            )
        )
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    return "\n".join("  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in rows)
