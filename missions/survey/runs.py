"""Who flies what of a survey in a plan: each vehicle's runs (adjacent pieces it flies one after the other,
flown as one back-and-forth), the lanes of each piece within its run, and the coverage the photos give."""

from __future__ import annotations

from collections.abc import Iterable

from missions.model import Mission
from missions.schedule import ScheduledTask, SurveyPlan, SurveyRun
from missions.survey.camera import photo_distance
from missions.survey.coverage import covered_fraction
from missions.survey.lanes import Pattern, pattern
from missions.survey.pieces import Layout, layout_of


def runs_of(mission: Mission, tasks: Iterable[ScheduledTask]) -> dict[str, list[list[ScheduledTask]]]:
    """Per survey task, its runs: a vehicle's pieces in time order, a run broken where the next piece is not
    adjacent to the last or the vehicle does another task between them."""
    by_vehicle: dict[str, list[ScheduledTask]] = {}
    for st in sorted(tasks, key=lambda t: (t.start, t.task)):
        for v in st.agents:
            by_vehicle.setdefault(v, []).append(st)
    out: dict[str, list[list[ScheduledTask]]] = {n: [] for n in mission.surveys}
    for _, mine in sorted(by_vehicle.items()):
        run: list[ScheduledTask] = []
        for st in mine:
            if run and _continues(mission, run, st):
                run.append(st)
                continue
            if run:
                out[_piece(mission, run[0])[0]].append(run)
            run = [st] if mission.tasks[st.task].piece is not None else []
        if run:
            out[_piece(mission, run[0])[0]].append(run)
    return out


def _piece(mission: Mission, st: ScheduledTask) -> tuple[str, int]:
    piece = mission.tasks[st.task].piece
    assert piece is not None
    return piece


def _continues(mission: Mission, run: list[ScheduledTask], st: ScheduledTask) -> bool:
    """Whether `st` is the next piece of the run: the same survey, adjacent, on in the run's direction."""
    if mission.tasks[st.task].piece is None:
        return False
    (task, k), (last_task, last) = _piece(mission, st), _piece(mission, run[-1])
    if task != last_task or abs(k - last) != 1:
        return False
    return len(run) < 2 or last - _piece(mission, run[-2])[1] == k - last


def piece_patterns(layout: Layout, vehicle: str, pieces: list[int]) -> list[Pattern]:
    """Each piece's share of one run, in flight order: rows in sweep order (reversed when the run goes back),
    lane directions alternating across the pieces as in one pattern."""
    f = layout.flyer(vehicle)
    trigger = photo_distance(f.footprint, layout.survey.front)
    back = len(pieces) > 1 and pieces[1] < pieces[0]
    out, parity = [], 0
    if len(pieces) == 1:  # flown alone: from the corner the layout chose, nearest its vehicle's start
        shape = layout.pieces[pieces[0] - 1]
        back, parity = shape.back, int(shape.flip)
    for k in pieces:
        rows = layout.rows[(k, vehicle)]
        rows = tuple(reversed(rows)) if back else rows
        out.append(pattern(rows, trigger, layout.survey.turnaround, layout.survey.angle, flip=parity % 2 == 1))
        parity += len(rows)
    return out


def survey_plans(mission: Mission, tasks: Iterable[ScheduledTask]) -> tuple[SurveyPlan, ...]:
    """The plan's surveys: each vehicle's runs with their lanes, and the share of the area the photos cover."""
    out = []
    for name, runs in runs_of(mission, tasks).items():
        layout = layout_of(mission, name)
        flown, shots = [], []
        for run in runs:
            vehicle = next(iter(run[0].agents))
            ks = [_piece(mission, st)[1] for st in run]
            parts = piece_patterns(layout, vehicle, ks)
            lanes = tuple((lane.start, lane.end) for p in parts for lane in p.lanes)
            fp = layout.flyer(vehicle).footprint
            shots += [(photo, fp) for p in parts for photo in p.photos()]
            flown.append(
                SurveyRun(
                    vehicle=vehicle,
                    pieces=tuple(ks),
                    start=run[0].start,
                    end=run[-1].end,
                    lanes=lanes,
                    photos=sum(lane.photos for p in parts for lane in p.lanes),
                    trigger=photo_distance(fp, layout.survey.front),
                    path=tuple(pt for p in parts for pt in p.path),
                )
            )
        covered = covered_fraction(layout.area, shots) if shots else 0.0
        out.append(SurveyPlan(task=name, area=layout.area.name, covered=covered, runs=tuple(flown)))
    return tuple(out)
