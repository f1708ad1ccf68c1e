"""The map as a character canvas, north up: points, roads (blocked ones as x), the vehicles where they are,
their homes (⌂) and the tracks of their live positions (•), the geofence (+ inclusion, # exclusion) and rally
points (⊕), the survey areas (* outline, ~ holes) with each vehicle's lanes in its colour and the photos
taken (◦), with a scale bar and a north arrow."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

from rich.text import Text
from textual.reactive import reactive
from textual.widget import Widget

from gcs.console.model import ConsoleState, planned_position
from gcs.console.survey_layers import SurveyLayers, lane_char, piece_points, survey_layers
from gcs.views.gantt import nice_step
from missions.fence import LocalZone, local_zones, to_local
from missions.model import Mission

TRACK, HOME, NORTH = "•", "⌂", "↑N"
KEEP_IN, KEEP_OUT, RALLY = "+", "#", "⊕"
AREA, HOLE, PHOTO = "*", "~", "◦"
LANES = ("─", "│", "╱", "╲")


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


@dataclass
class _Canvas:
    """Characters and styles on a grid, north up, `scale` metres per column (a row is two columns tall)."""

    rows: int
    width: int
    x0: float
    y1: float
    scale: float
    margin: int
    grid: list[list[str]] = field(init=False)
    style: list[list[str]] = field(init=False)

    def __post_init__(self) -> None:
        self.grid = [[" "] * self.width for _ in range(self.rows)]
        self.style = [[""] * self.width for _ in range(self.rows)]

    def cell(self, e: float, n: float) -> tuple[int, int]:
        return round((self.y1 - n) / (2 * self.scale)), self.margin + round((e - self.x0) / self.scale)

    def put(self, r: int, c: int, ch: str, st: str = "") -> None:
        if 0 <= r < self.rows and 0 <= c < self.width:
            self.grid[r][c], self.style[r][c] = ch, st

    def line(self, a: tuple[float, float], b: tuple[float, float], ch: str, st: str, *, ends: bool = False) -> None:
        ca, cb = self.cell(*a), self.cell(*b)
        for r, c in (ca, *_line(ca, cb), cb) if ends else _line(ca, cb):
            self.put(r, c, ch, st)

    def text(self) -> Text:
        out = Text(no_wrap=True, overflow="crop")
        for r in range(self.rows):
            for c in range(self.width):
                out.append(self.grid[r][c], style=self.style[r][c] or None)
            out.append("\n")
        return out


def draw_map(state: ConsoleState, width: int, height: int, selected: str | None = None) -> Text:
    """The canvas `width`×`height`, north up, one row ≈ two columns; under it the scale bar and the legend, on
    one line where they fit, else on two."""
    width, height = max(20, width), max(4, height)
    m = state.mission.map
    marks = markers(state)
    outlines, rally = fence_outlines(state.mission), rally_spots(state.mission)
    survey = survey_layers(state)
    legend = _legend(marks, bool(outlines), bool(rally), bool(survey))
    bar_room = max(0, width // 3)
    two_lines = bar_room + 2 + len(legend) > width and height >= 6
    rows = height - (2 if two_lines else 1)
    tracks = [track for track in state.tracks.values() if track]
    home_at = homes(state)
    spots = [
        *m.points.values(),
        *((k.east, k.north) for k in marks),
        *home_at,
        *(p for track in tracks for p in track),
        *(p for _, ring in outlines for p in ring),
        *rally,
        *survey.points(),
    ]
    if not spots:
        return Text("the mission has no map", style="dim")
    xs, ys = [p[0] for p in spots], [p[1] for p in spots]
    x0, x1, y0, y1 = min(xs), max(xs), min(ys), max(ys)
    pieces = piece_points(state.mission)
    named = {n: p for n, p in m.points.items() if n not in pieces}
    label_room = max((len(n) for n in named), default=0) + 2
    margin = 3  # room west of the westmost point for vehicles gathered there
    usable = max(2, width - label_room - margin)
    scale = max((x1 - x0) / (usable - 1), (y1 - y0) / max(1, rows - 1) / 2, 1e-6)
    canvas = _Canvas(rows=rows, width=width, x0=x0, y1=y1, scale=scale, margin=margin)
    _draw_ground(canvas, state, outlines, tracks, survey)
    _draw_points(canvas, named)
    for p in rally:
        canvas.put(*canvas.cell(*p), RALLY, "bold yellow")
    for h in home_at:
        canvas.put(*canvas.cell(*h), HOME, "bold magenta")
    _draw_vehicles(canvas, marks, selected)
    for i, ch in enumerate(NORTH):  # the top right corner, whatever is under it
        canvas.put(0, width - len(NORTH) + i, ch, "bold")
    out = canvas.text()
    bar = scale_bar(scale, bar_room)
    out.append(bar, style="bold")
    if two_lines:
        out.append("\n")
    elif bar:
        legend = "  " + legend
    out.append(legend[: max(0, width - (0 if two_lines else len(bar)))], style="dim")
    return out


def _legend(marks, fenced: bool, rally: bool, survey: bool) -> str:
    # a vehicle whose one-letter name is its symbol needs no key
    named = " ".join(f"{k.symbol}={k.name}" for k in marks if k.symbol.lower() != k.name.lower())
    extra = (f" {KEEP_IN}{KEEP_OUT} fence" if fenced else "") + (f" {RALLY} rally" if rally else "")
    extra += f" {AREA} area {HOLE} hole {LANES[0]} lanes {PHOTO} photo" if survey else ""
    return f"o point · road x blocked {TRACK} track {HOME} home{extra}  A live, a planned" + (
        f": {named}" if named else ""
    )


def _draw_ground(canvas: _Canvas, state: ConsoleState, outlines, tracks, survey: SurveyLayers) -> None:
    """Roads (blocked ones as x), fence outlines, survey areas and lanes, then the tracks driven over them and
    the photos taken."""
    m = state.mission.map
    blocked = {frozenset(b) for b in (*m.blocked, *state.blocked)}
    for road in m.roads:
        if road.a not in m.points or road.b not in m.points:
            continue
        closed = frozenset((road.a, road.b)) in blocked
        canvas.line(m.points[road.a], m.points[road.b], "x" if closed else "·", "bold red" if closed else "dim")
    for inclusion, ring in outlines:
        for a, b in zip(ring, [*ring[1:], ring[0]], strict=True):
            canvas.line(a, b, KEEP_IN if inclusion else KEEP_OUT, "green" if inclusion else "bold red", ends=True)
    for v in survey.vehicles:  # under the outlines, so that an area's edge stays whole
        for a, b in v.lanes:
            canvas.line(a, b, lane_char(a, b), v.colour, ends=True)
    for ring, ch, st in (
        *((r, AREA, "bold blue") for r in survey.outlines),
        *((r, HOLE, "blue") for r in survey.holes),
    ):
        for a, b in zip(ring, [*ring[1:], ring[0]], strict=True):
            canvas.line(a, b, ch, st, ends=True)
    for track in tracks:  # where the vehicles went, over the roads they drove
        for a, b in itertools.pairwise(track):
            canvas.line(a, b, TRACK, "green", ends=True)
        if len(track) == 1:
            canvas.put(*canvas.cell(*track[0]), TRACK, "green")
    for v in survey.vehicles:
        for p in v.photos:
            canvas.put(*canvas.cell(*p), PHOTO, f"bold {v.colour}")


def _draw_points(canvas: _Canvas, points) -> None:
    grid = canvas.grid
    for name, (e, n) in points.items():
        r, c = canvas.cell(e, n)
        canvas.put(r, c, "o", "bold")
        if 0 <= r < canvas.rows and grid[r][c + 1 : c + 2] in (["·"], [TRACK]):
            canvas.put(r, c + 1, " ")
        for k, ch in enumerate(name):  # one cell apart, so that a vehicle beside the point leaves it whole
            col = c + 2 + k
            if (
                0 <= r < canvas.rows
                and 0 <= col < canvas.width
                and grid[r][col] in (" ", "·", "x", TRACK, KEEP_IN, KEEP_OUT, AREA, HOLE, PHOTO, *LANES)
            ):
                canvas.put(r, col, ch, "cyan")


def _draw_vehicles(canvas: _Canvas, marks, selected: str | None) -> None:
    taken: set[tuple[int, int]] = set()
    for k in marks:
        r, c = _free(canvas.cell(k.east, k.north), taken, canvas.rows, canvas.width)
        taken.add((r, c))
        st = "bold reverse" if k.name == selected else ("bold green" if k.live else "bold")
        canvas.put(r, c, k.symbol, st)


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
