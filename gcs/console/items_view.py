"""The mission items of the selected vehicle, the current one marked ▶ and under the cursor."""

from __future__ import annotations

from rich.text import Text
from textual.app import ComposeResult
from textual.containers import Vertical
from textual.reactive import reactive
from textual.widgets import DataTable, Static

from gcs.itemtable import frame_name, located
from missions.model import Origin
from vehicles.geo import to_local
from vehicles.items import MissionItem

# all seven params: x, y, z are latitude, longitude and altitude where the command has a position,
# its param5..7 where it has none; east/north are metres from the mission's origin
COLUMNS = (
    "",
    "seq",
    "command",
    "p1",
    "p2",
    "p3",
    "p4",
    "lat|p5",
    "lon|p6",
    "alt|p7",
    "frame",
    "east",
    "north",
    "serves",
)


def _p(value: float | None) -> str:
    return "—" if value is None else f"{value:g}"


def item_cells(item: MissionItem, origin: Origin | None, current: bool, *, sent: bool = True) -> tuple[Text | str, ...]:
    """One item as a row, readable without colour: the current one marked ▶; an item the vehicle is not sent
    (PX4's mission has no home item) dimmed and said so."""
    name = item.command_name.removeprefix("MAV_CMD_").removeprefix("NAV_")
    east = north = "—"
    lat: str | Text
    lon: str | Text
    alt: str | Text
    if located(item):
        lat, lon, alt = f"{item.x:.7f}", f"{item.y:.7f}", f"{item.z:g}"
        if origin is not None:
            e, n = to_local(origin.lat, origin.lon, item.x, item.y)
            east, north = f"{e:.0f}", f"{n:.0f}"
    else:
        lat, lon, alt = (Text(f"{v:g}", style="italic") for v in (item.x, item.y, item.z))
    style = "bold reverse" if current else ("" if sent else "dim")
    serves = (item.ref or "") if sent else "not sent: the plan's home (this firmware keeps none in its mission)"
    return (
        Text("▶" if current else " ", style=style),
        Text(str(item.seq), style=style),
        Text(name, style=style),
        _p(item.param1),
        _p(item.param2),
        _p(item.param3),
        _p(item.param4),
        lat,
        lon,
        alt,
        frame_name(item.frame),
        east,
        north,
        serves,
    )


class ItemsView(Vertical):
    """Shows `items` of `vehicle`; `current` is the seq the vehicle reports as current."""

    DEFAULT_CSS = """
    ItemsView { height: 1fr; }
    ItemsView > #items-title { height: 1; }
    ItemsView > DataTable { height: 1fr; }
    """

    vehicle: reactive[str | None] = reactive(None)
    items: reactive[tuple[MissionItem, ...]] = reactive(())
    current: reactive[int | None] = reactive(None)
    items_from: int = 0  # the first seq the vehicle holds (PX4: 1)

    def __init__(self, *, origin: Origin | None = None, **kw) -> None:
        super().__init__(**kw)
        self.origin = origin

    def compose(self) -> ComposeResult:
        yield Static("", id="items-title")
        yield DataTable(cursor_type="row", id="items-table")

    def show(
        self, vehicle: str | None, items: tuple[MissionItem, ...], current: int | None, *, items_from: int = 0
    ) -> None:
        """Set all three at once, redrawing once (not at all when nothing changed: a redraw lays the screen out
        again, on the one loop); `items_from`: the first plan item the vehicle is sent."""
        shown = (self.vehicle, self.items, self.current, self.items_from)
        if shown == (vehicle, items, current, items_from) and self.is_mounted and self.query_one(DataTable).columns:
            return
        self.items_from = items_from
        with self.app.batch_update():
            self.set_reactive(ItemsView.vehicle, vehicle)
            self.set_reactive(ItemsView.items, items)
            self.set_reactive(ItemsView.current, current)
            self._redraw()

    def watch_vehicle(self) -> None:
        self._redraw()

    def watch_items(self) -> None:
        self._redraw()

    def watch_current(self) -> None:
        self._redraw()

    def _redraw(self) -> None:
        if not self.is_mounted:
            return
        table = self.query_one(DataTable)
        title = self.query_one("#items-title", Static)
        if not table.columns:
            for c in COLUMNS:
                table.add_column(c, key=c or "mark")
        table.clear()
        if self.vehicle is None:
            title.update("select a vehicle in the fleet table")
            return
        if not self.items:
            title.update(f"{self.vehicle}: no mission items yet (they come with the upload)")
            return
        where = f", current {self.current}" if self.current is not None else ""
        held = len([it for it in self.items if it.seq >= self.items_from])
        skipped = "0, the plan's home," if self.items_from == 1 else f"0–{self.items_from - 1}"
        count = f"{held} items" + (f" (item {skipped} not sent)" if self.items_from else "")
        title.update(f"{self.vehicle}: {count}{where}")
        for it in self.items:
            cells = item_cells(it, self.origin, it.seq == self.current, sent=it.seq >= self.items_from)
            table.add_row(*cells, key=str(it.seq))
        if self.current is not None:
            seqs = [it.seq for it in self.items]
            if self.current in seqs:
                table.move_cursor(row=seqs.index(self.current))

    def on_mount(self) -> None:
        self._redraw()
