"""Mission items as an operator reads them: one row per item with the plan element it serves."""

from __future__ import annotations

from collections.abc import Sequence

from vehicles.items import MissionItem


def format_items(items: Sequence[MissionItem], current: int | None = None) -> str:
    """A fixed-width table: seq, command, params, position, and the plan place/transition it serves."""
    rows = [("", "seq", "command", "params", "lat", "lon", "alt", "serves")]
    for it in items:
        params = " ".join("-" if p is None else f"{p:g}" for p in (it.param1, it.param2, it.param3, it.param4))
        where = it.xy_scale == 1e7 and (it.x != 0.0 or it.y != 0.0)
        if it.xy_scale != 1e7 and (it.x or it.y or it.z):  # a command without a position: param5..7 are values
            params += " | " + " ".join(f"{v:g}" for v in (it.x, it.y, it.z))
        rows.append((">" if it.seq == current else "", str(it.seq), it.command_name.removeprefix("MAV_CMD_"), params,
                     f"{it.x:.7f}" if where else "", f"{it.y:.7f}" if where else "", f"{it.z:g}" if where else "",
                     it.ref or ""))
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    return "\n".join("  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in rows)
