"""The map as a character canvas: points, roads (blocked ones as x), vehicles where they are."""

from __future__ import annotations

from dataclasses import dataclass

from rich.text import Text
from textual.reactive import reactive
from textual.widget import Widget

from gcs.console.model import ConsoleState, planned_position


@dataclass(frozen=True, kw_only=True)
class Marker:
    symbol: str
    east: float
    north: float
    live: bool  # False: where the plan has it (no telemetry)
    name: str


def markers(state: ConsoleState) -> tuple[Marker, ...]:
    """A marker per vehicle: its telemetry position, else its planned position at `now` (or its start)."""
    names = [v.name for v in state.vehicles] or list(state.mission.vehicles)
    firsts = [n[:1].upper() for n in names]
    out = []
    for i, name in enumerate(names):
        symbol = firsts[i] if firsts.count(firsts[i]) == 1 else str((i + 1) % 10)
        row = state.vehicle(name)
        if row is not None and row.position is not None:
            out.append(Marker(symbol=symbol, east=row.position[0], north=row.position[1], live=True, name=name))
            continue
        pos = None
        if state.schedule is not None:
            pos = planned_position(state.mission, state.schedule, name, state.now or 0.0)
        elif name in state.mission.vehicles:
            pos = state.mission.map.points.get(state.mission.vehicles[name].start)
        if pos is not None:
            out.append(Marker(symbol=symbol.lower(), east=pos[0], north=pos[1], live=False, name=name))
    return tuple(out)


def draw_map(state: ConsoleState, width: int, height: int, selected: str | None = None) -> Text:
    """The canvas `width`×`height` (the last line is the legend), north up, one row ≈ two columns."""
    width, height = max(20, width), max(4, height)
    rows = height - 1
    m = state.mission.map
    marks = markers(state)
    xs = [p[0] for p in m.points.values()] + [k.east for k in marks]
    ys = [p[1] for p in m.points.values()] + [k.north for k in marks]
    if not xs:
        return Text("the mission has no map", style="dim")
    x0, x1, y0, y1 = min(xs), max(xs), min(ys), max(ys)
    label_room = max((len(n) for n in m.points), default=0) + 2
    margin = 3  # room west of the westmost point for vehicles gathered there
    usable = max(2, width - label_room - margin)
    # metres per column; a row is two columns tall on a terminal
    scale = max((x1 - x0) / (usable - 1), (y1 - y0) / max(1, rows - 1) / 2, 1e-6)

    def cell(e: float, n: float) -> tuple[int, int]:
        return round((y1 - n) / (2 * scale)), margin + round((e - x0) / scale)

    grid = [[" "] * width for _ in range(rows)]
    style = [[""] * width for _ in range(rows)]

    def put(r: int, c: int, ch: str, st: str = "") -> None:
        if 0 <= r < rows and 0 <= c < width:
            grid[r][c], style[r][c] = ch, st

    blocked = {frozenset(b) for b in (*m.blocked, *state.blocked)}
    for road in m.roads:
        if road.a not in m.points or road.b not in m.points:
            continue
        closed = frozenset((road.a, road.b)) in blocked
        for r, c in _line(cell(*m.points[road.a]), cell(*m.points[road.b])):
            put(r, c, "x" if closed else "·", "bold red" if closed else "dim")
    for name, (e, n) in m.points.items():
        r, c = cell(e, n)
        put(r, c, "o", "bold")
        if grid[r][c + 1:c + 2] == ["·"]:
            put(r, c + 1, " ")
        for k, ch in enumerate(name):  # one cell apart, so that a vehicle beside the point leaves it whole
            if 0 <= c + 2 + k < width and grid[r][c + 2 + k] in (" ", "·", "x"):
                put(r, c + 2 + k, ch, "cyan")
    taken: set[tuple[int, int]] = set()
    for k in marks:
        r, c = _free(cell(k.east, k.north), taken, rows, width)
        taken.add((r, c))
        st = "bold reverse" if k.name == selected else ("bold green" if k.live else "bold")
        put(r, c, k.symbol, st)
    out = Text(no_wrap=True, overflow="crop")
    for r in range(rows):
        for c in range(width):
            out.append(grid[r][c], style=style[r][c] or None)
        out.append("\n")
    named = " ".join(k.symbol if k.symbol.lower() == k.name.lower() else f"{k.symbol}={k.name}" for k in marks)
    out.append(f"o point  · road  x blocked  A live/a planned: {named}"[:width], style="dim")
    return out


_AROUND = ((0, 0), (0, -1), (-1, 0), (1, 0), (0, -2), (-1, -1), (1, -1), (0, 1), (-1, 1), (1, 1))


def _free(at: tuple[int, int], taken: set[tuple[int, int]], rows: int, width: int) -> tuple[int, int]:
    """The cell nearest `at` that no other vehicle uses, so that vehicles together stay countable."""
    for dr, dc in _AROUND:
        r, c = at[0] + dr, at[1] + dc
        if 0 <= r < rows and 0 <= c < width and (r, c) not in taken:
            return r, c
    return at


def _line(a: tuple[int, int], b: tuple[int, int]) -> list[tuple[int, int]]:
    """Bresenham's cells from a to b, ends excluded (the points are drawn over them)."""
    (r0, c0), (r1, c1) = a, b
    dr, dc = abs(r1 - r0), abs(c1 - c0)
    sr, sc = (1 if r1 > r0 else -1), (1 if c1 > c0 else -1)
    err = dc - dr
    out = []
    r, c = r0, c0
    while (r, c) != (r1, c1):
        e2 = 2 * err
        if e2 > -dr:
            err -= dr
            c += sc
        if e2 < dc:
            err += dc
            r += sr
        out.append((r, c))
    return out[:-1]


class MapView(Widget):
    """The mission map with the fleet on it; `selected` is drawn in reverse video."""

    DEFAULT_CSS = "MapView { height: 1fr; min-height: 6; }"

    state: reactive[ConsoleState | None] = reactive(None)
    selected: reactive[str | None] = reactive(None)

    def render(self) -> Text:
        if self.state is None:
            return Text("")
        return draw_map(self.state, self.size.width, self.size.height, self.selected)
