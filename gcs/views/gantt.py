"""A Schedule as Gantt rows: per vehicle, lanes of task and travel bars (shared by the console and SVG)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from missions.model import Mission
from missions.schedule import Schedule


@dataclass(frozen=True, kw_only=True)
class Bar:
    kind: Literal["task", "travel"]
    label: str  # task name, or "from→to" for travel
    start: float
    end: float
    task: str | None = None
    detail: str = ""  # recipe and services, or the road path


@dataclass(frozen=True, kw_only=True)
class GanttRow:
    vehicle: str
    lanes: tuple[tuple[Bar, ...], ...]  # bars in one lane never overlap


def gantt_rows(schedule: Schedule, mission: Mission | None = None) -> tuple[GanttRow, ...]:
    """One row per vehicle (the mission's order, else sorted): its tasks and travel, in lanes."""
    names = list(mission.vehicles) if mission is not None else []
    names += [a for a in schedule.agents() if a not in names]
    rows = []
    for v in names:
        bars = [
            Bar(
                kind="task",
                label=t.task,
                start=t.start,
                end=t.end,
                task=t.task,
                detail=f"{t.recipe}: {', '.join(f'{s}×{n}' for s, n in sorted(t.agents[v].items()))}",
            )
            for t in schedule.tasks
            if v in t.agents
        ]
        bars += [
            Bar(
                kind="travel", label=f"{leg.origin}→{leg.to}", start=leg.start, end=leg.end, detail=" → ".join(leg.path)
            )
            for leg in schedule.travel
            if leg.agent == v
        ]
        rows.append(GanttRow(vehicle=v, lanes=pack_lanes(bars)))
    return tuple(rows)


def pack_lanes(bars: list[Bar]) -> tuple[tuple[Bar, ...], ...]:
    """The bars in as few lanes as none overlap in."""
    # greedy interval colouring: tasks first so that travel never pushes a task to a second lane
    lanes: list[list[Bar]] = []
    for bar in sorted(bars, key=lambda b: (b.kind != "task", b.start, b.end, b.label)):
        for lane in lanes:
            if all(bar.end <= o.start or bar.start >= o.end for o in lane):
                lane.append(bar)
                break
        else:
            lanes.append([bar])
    return tuple(tuple(sorted(lane, key=lambda b: b.start)) for lane in lanes) or ((),)


def horizon(schedule: Schedule) -> float:
    """The time axis' end: the makespan, or the last travel end if later; at least 1 s."""
    ends = [schedule.makespan, *(leg.end for leg in schedule.travel), *(t.end for t in schedule.tasks)]
    return max(1.0, *ends)


def nice_step(span: float, ticks: int) -> float:
    """A round tick spacing (1, 2, 5 × 10^k) giving about `ticks` ticks over `span`."""
    raw = span / max(1, ticks)
    k = 1.0
    while k * 10 <= raw:
        k *= 10
    for m in (1, 2, 5, 10):
        if m * k >= raw:
            return m * k
    return 10 * k
