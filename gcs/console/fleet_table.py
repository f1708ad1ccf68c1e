"""The fleet table: one row per vehicle, its heartbeat health as a symbol and a word as well as a colour."""

from __future__ import annotations

from rich.text import Text
from textual.message import Message
from textual.reactive import reactive
from textual.widgets import DataTable

from gcs.console.model import VehicleRow

COLUMNS = ("vehicle", "sys", "kind", "mode", "armed", "batt", "heartbeat", "item", "link")
_HEALTH = {"ok": ("●", "ok", "green"), "late": ("▲", "late", "yellow"), "lost": ("✗", "LOST", "bold red"),
           "none": ("○", "none", "dim")}


def cells(row: VehicleRow) -> tuple[Text | str, ...]:
    """The row's cells, readable without colour."""
    symbol, word, colour = _HEALTH[row.health]
    age = f" {row.heartbeat_age:.1f}s" if row.heartbeat_age is not None else ""
    armed = "—" if row.armed is None else ("ARMED" if row.armed else "no")
    batt = "—" if row.battery is None else f"{row.battery}%"
    if row.current_item is None:
        item = "—"
    else:
        item = f"{row.current_item}/{row.total_items}" if row.total_items is not None else str(row.current_item)
    link = {None: "—", True: "up", False: "DOWN"}[row.link_up]
    return (Text(row.name, style="bold"), str(row.sysid), row.kind, row.mode or "—",
            Text(armed, style="bold" if row.armed else ""), batt,
            Text(f"{symbol} {word}{age}", style=colour), item, f"{link} {short_url(row.link)}")


def short_url(url: str) -> str:
    """The link URL without the loopback host, which every local link shares."""
    for host in ("127.0.0.1", "[::1]", "localhost"):
        url = url.replace(f"://{host}:", ":")
    return url


class FleetTable(DataTable):
    """Vehicles from `rows`; moving the cursor posts VehicleSelected."""

    class VehicleSelected(Message):
        def __init__(self, name: str) -> None:
            super().__init__()
            self.name = name

    rows_data: reactive[tuple[VehicleRow, ...]] = reactive(())

    def __init__(self, **kw) -> None:
        super().__init__(cursor_type="row", zebra_stripes=False, **kw)

    def watch_rows_data(self, old: tuple[VehicleRow, ...], new: tuple[VehicleRow, ...]) -> None:
        if not self.columns:
            for c in COLUMNS:
                self.add_column(c, key=c)
        if [r.name for r in old] == [r.name for r in new] and self.row_count == len(new):
            for r in new:
                for key, value in zip(COLUMNS, cells(r), strict=True):
                    self.update_cell(r.name, key, value, update_width=True)
            return
        cursor = self.cursor_row
        self.clear()
        for r in new:
            self.add_row(*cells(r), key=r.name)
        if new:
            self.move_cursor(row=min(cursor, len(new) - 1))

    def on_data_table_row_highlighted(self, event: DataTable.RowHighlighted) -> None:
        event.stop()
        if event.row_key.value is not None:
            self.post_message(self.VehicleSelected(event.row_key.value))
