"""The fleet table: one row per vehicle, its heartbeat health as a symbol and a word as well as a colour.

What a field operator reads first — mode, arming, battery, altitude, speed, GPS, distance home, link
health, mission progress — always fits; sysid, kind and the link URL join them when the terminal is wide.
"""

from __future__ import annotations

from rich.text import Text
from textual.events import Resize
from textual.message import Message
from textual.reactive import reactive
from textual.widgets import DataTable

from gcs.console.model import VehicleRow

COLUMNS = (
    "vehicle",
    "sys",
    "kind",
    "mode",
    "armed",
    "batt",
    "alt m",
    "speed",
    "gps",
    "home m",
    "heartbeat",
    "item",
    "link",
)
NARROW = tuple(c for c in COLUMNS if c not in ("sys", "kind", "link"))
MEDIUM = tuple(c for c in COLUMNS if c != "link")
MEDIUM_FROM, WIDE_FROM = 92, 110  # table widths (columns) from which sysid and kind, then the link are shown
_HEALTH = {
    "ok": ("●", "ok", "green"),
    "late": ("▲", "late", "yellow"),
    "lost": ("✗", "LOST", "bold red"),
    "none": ("○", "none", "dim"),
}
_FIX = {"no GPS": "none", "RTK float": "RTKflt", "RTK fixed": "RTKfix"}
_GOOD_FIX = frozenset({"3D", "DGPS", "RTK float", "RTK fixed", "static", "PPP"})


def _metres(x: float | None) -> str:
    """1.2, 35, 1.4k: a figure that stays short whatever the distance."""
    if x is None:
        return "—"
    if abs(x) >= 10_000:
        return f"{x / 1000:.0f}k"
    if abs(x) >= 1000:
        return f"{x / 1000:.1f}k"
    return f"{x:.1f}" if abs(x) < 10 else f"{x:.0f}"


def gps_cell(row: VehicleRow) -> Text:
    """`3D 10`: the fix and the satellites; a fix without a position estimate stands out."""
    if row.gps_fix is None:
        return Text("—")
    sats = "" if row.satellites is None else f" {row.satellites}"
    good = row.gps_fix in _GOOD_FIX
    return Text(_FIX.get(row.gps_fix, row.gps_fix) + sats, style="" if good else "bold yellow")


def cells(row: VehicleRow) -> dict[str, Text | str]:
    """The row's cells by column, readable without colour."""
    symbol, word, colour = _HEALTH[row.health]
    age = f" {row.heartbeat_age:.1f}s" if row.heartbeat_age is not None else ""
    armed = "—" if row.armed is None else ("ARMED" if row.armed else "no")
    batt = "—" if row.battery is None else f"{row.battery}%"
    if row.current_item is None:
        item = "—"
    else:
        item = f"{row.current_item}/{row.total_items}" if row.total_items is not None else str(row.current_item)
    link = {None: "—", True: "up", False: "DOWN"}[row.link_up]
    speed = "—" if row.ground_speed is None else f"{row.ground_speed:.1f}"
    return {
        "vehicle": Text(row.name, style="bold"),
        "sys": str(row.sysid),
        "kind": row.kind,
        "mode": row.mode or "—",
        "armed": Text(armed, style="bold" if row.armed else ""),
        "batt": batt,
        "alt m": _metres(row.altitude),
        "speed": speed,
        "gps": gps_cell(row),
        "home m": _metres(row.home_distance),
        "heartbeat": Text(f"{symbol} {word}{age}", style=colour),
        "item": item,
        "link": f"{link} {short_url(row.link)}",
    }


def short_url(url: str) -> str:
    """The link URL without the loopback host, which every local link shares."""
    for host in ("127.0.0.1", "[::1]", "localhost"):
        url = url.replace(f"://{host}:", ":")
    return url


def columns_for(width: int) -> tuple[str, ...]:
    """The columns a table `width` wide shows (speed in m/s, altitude above home and distance home in m)."""
    return COLUMNS if width >= WIDE_FROM else MEDIUM if width >= MEDIUM_FROM else NARROW


class FleetTable(DataTable):
    """Vehicles from `rows`; moving the cursor posts VehicleSelected."""

    class VehicleSelected(Message):
        def __init__(self, name: str) -> None:
            super().__init__()
            self.name = name

    rows_data: reactive[tuple[VehicleRow, ...]] = reactive(())

    def __init__(self, **kw) -> None:
        super().__init__(cursor_type="row", zebra_stripes=False, **kw)
        self.shown: tuple[str, ...] = ()

    def on_resize(self, event: Resize) -> None:
        if columns_for(event.size.width) != self.shown:
            self._rebuild(self.rows_data)

    def _rebuild(self, rows: tuple[VehicleRow, ...]) -> None:
        cursor = self.cursor_row
        self.clear(columns=True)
        self.shown = columns_for(self.size.width or 80)
        for c in self.shown:
            self.add_column(c, key=c)
        for r in rows:
            shown = cells(r)
            self.add_row(*(shown[c] for c in self.shown), key=r.name)
        if rows:
            self.move_cursor(row=min(cursor, len(rows) - 1))

    def watch_rows_data(self, old: tuple[VehicleRow, ...], new: tuple[VehicleRow, ...]) -> None:
        same = [r.name for r in old] == [r.name for r in new] and self.row_count == len(new)
        if self.shown and same and self.shown == columns_for(self.size.width or 80):
            for r in new:
                shown = cells(r)
                for key in self.shown:
                    self.update_cell(r.name, key, shown[key], update_width=True)
            return
        self._rebuild(new)

    def on_data_table_row_highlighted(self, event: DataTable.RowHighlighted) -> None:
        event.stop()
        if event.row_key.value is not None:
            self.post_message(self.VehicleSelected(event.row_key.value))
