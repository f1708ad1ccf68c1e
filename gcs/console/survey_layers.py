"""What the console draws of the mission's surveys (no Textual here): each area's outline and holes, each
vehicle's lanes in its colour and the photos it took, and on the timeline each survey task over its pieces."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

from gcs.console.model import ConsoleState
from missions.model import Mission

Point = tuple[float, float]
Ring = tuple[Point, ...]

# one colour per vehicle, by its place in the mission file; none of the map's green (tracks, keep-in) or red
PALETTE = ("cyan", "magenta", "yellow", "bright_blue", "bright_cyan", "bright_magenta", "orange3", "purple")


@dataclass(frozen=True, kw_only=True)
class VehicleLanes:
    """One vehicle's survey lanes (camera on between the ends) and the photos it took, in its colour."""

    vehicle: str
    colour: str
    lanes: tuple[tuple[Point, Point], ...]
    photos: tuple[Point, ...]


@dataclass(frozen=True, kw_only=True)
class SurveyLayers:
    """The areas' outer rings, their holes, and per vehicle its lanes and photos."""

    outlines: tuple[Ring, ...] = ()
    holes: tuple[Ring, ...] = ()
    vehicles: tuple[VehicleLanes, ...] = ()

    def __bool__(self) -> bool:
        return bool(self.outlines or self.vehicles)

    def points(self) -> Iterator[Point]:
        """Every point drawn, for the map's extent."""
        for ring in (*self.outlines, *self.holes):
            yield from ring
        for v in self.vehicles:
            for a, b in v.lanes:
                yield a
                yield b
            yield from v.photos


@dataclass(frozen=True, kw_only=True)
class SurveySpan:
    """A survey task on the timeline: from its first piece's start to its last piece's end."""

    task: str
    pieces: tuple[str, ...]  # the pieces' task names (T#k) in the plan, by number
    vehicles: tuple[str, ...]
    start: float
    end: float
    done: bool  # every piece done
    late: bool  # a piece diagnosed late


def piece_points(mission: Mission) -> frozenset[str]:
    """The map points the planner made for survey pieces (where a pattern starts): drawn as lanes, not named."""
    return frozenset(t.at for t in mission.tasks.values() if t.piece is not None and t.at is not None)


def colour_of(mission: Mission, vehicle: str) -> str:
    """The vehicle's colour on the map: its lanes and photos."""
    names = list(mission.vehicles)
    return PALETTE[names.index(vehicle) % len(PALETTE)] if vehicle in names else "white"


def survey_layers(state: ConsoleState) -> SurveyLayers:
    """The areas of the mission, the lanes of the plan (if any) and the photos heard, vehicles in file order."""
    mission = state.mission
    lanes: dict[str, list[tuple[Point, Point]]] = {}
    if state.schedule is not None:
        for survey in state.schedule.surveys:
            for run in survey.runs:
                lanes.setdefault(run.vehicle, []).extend(run.lanes)
    others = sorted({*lanes, *state.photos} - set(mission.vehicles))  # photos from a vehicle not in the file
    named = [n for n in (*mission.vehicles, *others) if lanes.get(n) or state.photos.get(n)]
    return SurveyLayers(
        outlines=tuple(a.polygon for a in mission.areas.values()),
        holes=tuple(h for a in mission.areas.values() for h in a.holes),
        vehicles=tuple(
            VehicleLanes(
                vehicle=n,
                colour=colour_of(mission, n),
                lanes=tuple(lanes.get(n, ())),
                photos=state.photos.get(n, ()),
            )
            for n in named
        ),
    )


def lane_char(a: Point, b: Point) -> str:
    """The character a lane from a to b is drawn with on the map, where a row is two columns tall."""
    cols, rows = b[0] - a[0], (b[1] - a[1]) / 2
    if abs(rows) <= 0.4 * abs(cols):
        return "─"
    if abs(cols) <= 0.4 * abs(rows):
        return "│"
    return "╱" if (cols > 0) == (rows > 0) else "╲"


def survey_spans(state: ConsoleState) -> tuple[SurveySpan, ...]:
    """Each survey task whose pieces the plan places, in the order of its first start."""
    if state.schedule is None:
        return ()
    pieces: dict[str, list[tuple[int, str, float, float, tuple[str, ...]]]] = {}
    for t in state.schedule.tasks:
        task = state.mission.tasks.get(t.task)
        if task is None or task.piece is None:
            continue
        survey, k = task.piece
        pieces.setdefault(survey, []).append((k, t.task, t.start, t.end, tuple(t.agents)))
    spans = []
    for survey, found in pieces.items():
        found.sort()
        names = tuple(name for _, name, *_ in found)
        vehicles = tuple(dict.fromkeys(v for *_, agents in found for v in agents))
        spans.append(
            SurveySpan(
                task=survey,
                pieces=names,
                vehicles=vehicles,
                start=min(s for _, _, s, _, _ in found),
                end=max(e for _, _, _, e, _ in found),
                done=all(n in state.done_tasks for n in names),
                late=any(n in state.late_tasks for n in names),
            )
        )
    return tuple(sorted(spans, key=lambda s: (s.start, s.task)))
