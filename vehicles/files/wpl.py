"""QGC WPL 110 `.waypoints` files, as Mission Planner and MAVProxy read and write them.

One tab-separated line per item: seq, current, frame, command, param1-4, x (lat), y (lon),
z (alt), autocontinue. Unset params are written 0, never `nan`: Mission Planner refuses a line holding
`nan`, and ArduPilot refuses a NaN param (`MAV_MISSION_INVALID_PARAMn`) that MAVProxy's loader would send
as read. `nan` written by other tools is still read (as unset). Lat/lon are written as the wire's 1e-7
degrees with 8 decimals and params/alt so that their float32 survives, so a file read back is equal on
the wire to what was written (an unset param reads back 0).
"""

from __future__ import annotations

import math
import os
import struct
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from vehicles.files.errors import ItemsFileError
from vehicles.items import MissionItem

HEADER = "QGC WPL 110"


def _f32(value: float) -> float:
    return struct.unpack("<f", struct.pack("<f", value))[0]


def _num(value: float | None) -> str:
    """Mission Planner's fixed 6 decimals when that keeps the float32 the wire carries, else 9 digits."""
    if value is None or math.isnan(value):
        value = 0.0
    wire = _f32(value)
    text = f"{wire:.6f}"
    # 9 significant digits always give a float32 back exactly.
    return text if _f32(float(text)) == wire else f"{wire:.9g}"


def as_written(item: MissionItem) -> MissionItem:
    """The item as a `.waypoints` file keeps it: unset params are 0."""
    p = [0.0 if v is None or math.isnan(v) else v for v in (item.param1, item.param2, item.param3, item.param4)]
    return replace(item, param1=p[0], param2=p[1], param3=p[2], param4=p[3])


def dumps_wpl(items: Sequence[MissionItem]) -> str:
    """The text of a `.waypoints` file for items (seq 0 is home on ArduPilot)."""
    lines = [HEADER]
    for it in items:
        # x/y as the wire will carry them (1e-7 degrees), so that reading back gives the same ints.
        x, y = (v / it.xy_scale for v in it.wire_xy())
        lines.append(
            "\t".join(
                [
                    str(it.seq),
                    str(it.current),
                    str(it.frame),
                    str(it.command),
                    _num(it.param1),
                    _num(it.param2),
                    _num(it.param3),
                    _num(it.param4),
                    f"{x:.8f}",
                    f"{y:.8f}",
                    _num(it.z),
                    str(it.autocontinue),
                ]
            )
        )
    return "\n".join(lines) + "\n"


def _int(text: str, source: str, line: int, what: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise ItemsFileError(source, f"{what} must be an integer, got {text!r}", line) from None


def _float(text: str, source: str, line: int, what: str) -> float | None:
    try:
        value = float(text)
    except ValueError:
        raise ItemsFileError(source, f"{what} must be a number, got {text!r}", line) from None
    return None if math.isnan(value) else value


_PARAM_NAMES = ("param1", "param2", "param3", "param4")


def loads_wpl(text: str, source: str = "<waypoints>") -> tuple[MissionItem, ...]:
    """Items from the text of a `.waypoints` file; ItemsFileError names the line that is wrong."""
    lines = text.splitlines()
    if not lines or lines[0].strip() != HEADER:
        first = lines[0].strip()[:40] if lines else ""
        raise ItemsFileError(source, f"expected the header {HEADER!r}, got {first!r}", 1)
    items: list[MissionItem] = []
    for number, raw in enumerate(lines[1:], start=2):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        f = line.split()
        if len(f) != 12:
            raise ItemsFileError(source, f"expected 12 tab-separated values, got {len(f)}", number)
        seq = _int(f[0], source, number, "seq")
        if seq != len(items):
            raise ItemsFileError(
                source, f"items must be numbered from 0 in order: expected {len(items)}, got {seq}", number
            )
        command = _int(f[3], source, number, "command")
        if seq == 0 and command == 0:
            command = mavlink.MAV_CMD_NAV_WAYPOINT  # Mission Planner's home line (mavwp does the same)
        params = [_float(v, source, number, n) for v, n in zip(f[4:8], _PARAM_NAMES, strict=True)]
        coords = []
        for v, n in zip(f[8:11], ("x (latitude)", "y (longitude)", "z (altitude)"), strict=True):
            c = _float(v, source, number, n)
            coords.append(0.0 if c is None else c)
        items.append(
            MissionItem(
                seq=seq,
                current=_int(f[1], source, number, "current"),
                frame=_int(f[2], source, number, "frame"),
                command=command,
                param1=params[0],
                param2=params[1],
                param3=params[2],
                param4=params[3],
                x=coords[0],
                y=coords[1],
                z=coords[2],
                autocontinue=_int(f[11], source, number, "autocontinue"),
            )
        )
    return tuple(items)


def write_wpl(path: str | os.PathLike, items: Sequence[MissionItem]) -> Path:
    """Write a `.waypoints` file; returns its path."""
    p = Path(path)
    try:
        p.write_text(dumps_wpl(items), encoding="utf-8")
    except OSError as e:
        raise ItemsFileError(str(p), f"cannot write: {e.strerror}") from None
    return p


def read_wpl(path: str | os.PathLike) -> tuple[MissionItem, ...]:
    """Read a `.waypoints` file."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise ItemsFileError(str(p), f"cannot read: {getattr(e, 'strerror', None) or e}") from None
    return loads_wpl(text, str(p))
