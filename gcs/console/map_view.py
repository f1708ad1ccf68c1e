"""The map as a character canvas, north up: points, roads (blocked ones as x), the vehicles where they are,
their homes (⌂) and the tracks of their live positions (•), the geofence (+ inclusion, # exclusion) and rally
points (⊕), with a scale bar and a north arrow."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

from rich.text import Text
from textual.reactive import reactive
from textual.widget import Widget

from gcs.console.model import ConsoleState, planned_position
from gcs.views.gantt import nice_step
from missions.fence import LocalZone, local_zones, to_local
from missions.model import Mission

TRACK, HOME, NORTH = "•", "⌂", "↑N"
KEEP_IN, KEEP_OUT, RALLY = "+", "#", "⊕"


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


def homes(state: ConsoleState) -> tuple[tuple[float, float], ...]:
    """Where the vehicles' homes are (HOME_POSITION), each place once."""
    out: list[tuple[float, float]] = []
    for v in state.vehicles:
        if v.home is not None and all(abs(v.home[0] - h[0]) > 1 or abs(v.home[1] - h[1]) > 1 for h in out):
            out.append(v.home)
    return tuple(out)


def fence_outlines(mission: Mission) -> list[tuple[bool, list[tuple[float, float]]]]:
    """Every zone of the mission's and the vehicles' own geofences, each once: (inclusion, closed outline in
    metres; a circle as 48 points)."""
    zones: list[LocalZone] = []
    seen = set()
    for fence in (mission.geofence, *(v.geofence for v in mission.vehicles.values() if v.geofence)):
        for z in local_zones(mission.origin, fence):
            key = (z.inclusion, z.polygon, z.center, z.radius)
            if key not in seen:
                seen.add(key)
                zones.append(z)
    out = []
    for z in zones:
        if z.center is not None:
            (e, n), r = z.center, z.radius
            ring = [(e + r * math.sin(2 * math.pi * k / 48), n + r * math.cos(2 * math.pi * k / 48)) for k in range(48)]
        else:
            ring = list(z.polygon)
        out.append((z.inclusion, ring))
    return out


def rally_spots(mission: Mission) -> list[tuple[float, float]]:
    """The rally points of the mission and of every vehicle, in metres, each place once."""
    points = [*mission.rally, *(p for v in mission.vehicles.values() if v.rally for p in v.rally)]
    return list(dict.fromkeys(to_local(mission.origin, p.lat, p.lon) for p in points))


def scale_bar(metres_per_column: float, room: int) -> str:
    """`├────┤ 50 m`: a round distance drawn to the map's scale, at most `room` characters long."""
    for target in (12, 8, 5, 3):
        step = nice_step(metres_per_column * target, 1)
        cols = round(step / metres_per_column)
        label = f" {step / 1000:g} km" if step >= 1000 else f" {step:g} m"
        if cols >= 2 and cols + 2 + len(label) <= room:
            return "├" + "─" * cols + "┤" + label
    return ""


def draw_map(state: ConsoleState, width: int, height: int, selected: str | None = None) -> Text:
    """The canvas `width`×`height`, north up, one row ≈ two columns; under it the scale bar and the legend, on
    one line where they fit, else on two."""
    width, height = max(20, width), max(4, height)
    m = state.mission.map
    marks = markers(state)
    # a vehicle whose one-letter name is its symbol needs no key
    named = " ".join(f"{k.symbol}={k.name}" for k in marks if k.symbol.lower() != k.name.lower())
    outlines, rally = fence_outlines(state.mission), rally_spots(state.mission)
    fenced = (f" {KEEP_IN}{KEEP_OUT} fence" if outlines else "") + (f" {RALLY} rally" if rally else "")
    legend = f"o point · road x blocked {TRACK} track {HOME} home{fenced}  A live, a planned" + (
        f": {named}" if named else ""
    )
    bar_room = max(0, width // 3)
    two_lines = bar_room + 2 + len(legend) > width and height >= 6
    rows = height - (2 if two_lines else 1)
    tracks = {name: track for name, track in state.tracks.items() if track}
    home_at = homes(state)
    spots = [
        *m.points.values(),
        *((k.east, k.north) for k in marks),
        *home_at,
        *(p for track in tracks.values() for p in track),
        *(p for _, ring in outlines for p in ring),
        *rally,
    ]
    if not spots:
        return Text("the mission has no map", style="dim")
    xs, ys = [p[0] for p in spots], [p[1] for p in spots]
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
    for inclusion, ring in outlines:
        cells = [cell(*p) for p in ring]
        for a, b in zip(cells, cells[1:] + cells[:1], strict=True):
            for r, c in (a, *_line(a, b)):
                put(r, c, KEEP_IN if inclusion else KEEP_OUT, "green" if inclusion else "bold red")
    for track in tracks.values():  # where the vehicles went, over the roads they drove
        cells = [cell(*p) for p in track]
        for a, b in itertools.pairwise(cells):
            for r, c in (a, *_line(a, b), b):
                put(r, c, TRACK, "green")
        if len(cells) == 1:
            put(*cells[0], TRACK, "green")
    for name, (e, n) in m.points.items():
        r, c = cell(e, n)
        put(r, c, "o", "bold")
        if grid[r][c + 1 : c + 2] in (["·"], [TRACK]):
            put(r, c + 1, " ")
        for k, ch in enumerate(name):  # one cell apart, so that a vehicle beside the point leaves it whole
            if 0 <= c + 2 + k < width and grid[r][c + 2 + k] in (" ", "·", "x", TRACK, KEEP_IN, KEEP_OUT):
                put(r, c + 2 + k, ch, "cyan")
    for p in rally:
        put(*cell(*p), RALLY, "bold yellow")
    for h in home_at:
        put(*cell(*h), HOME, "bold magenta")
    taken: set[tuple[int, int]] = set()
    for k in marks:
        r, c = _free(cell(k.east, k.north), taken, rows, width)
        taken.add((r, c))
        st = "bold reverse" if k.name == selected else ("bold green" if k.live else "bold")
        put(r, c, k.symbol, st)
    for i, ch in enumerate(NORTH):  # the top right corner, whatever is under it
        put(0, width - len(NORTH) + i, ch, "bold")
    out = Text(no_wrap=True, overflow="crop")
    for r in range(rows):
        for c in range(width):
            out.append(grid[r][c], style=style[r][c] or None)
        out.append("\n")
    bar = scale_bar(scale, bar_room)
    out.append(bar, style="bold")
    if two_lines:
        out.append("\n")
    elif bar:
        legend = "  " + legend
    out.append(legend[: max(0, width - (0 if two_lines else len(bar)))], style="dim")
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
