"""A survey task's pieces as one task (missions.survey.expand): all of them done or none, its window and
`max_latency` held by the whole, from its first piece's start to its last piece's end, not by each piece."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from missions.planner.model import PlanModel, TaskVars


def add_survey_groups(model: PlanModel) -> None:
    """Per survey task: its pieces present together; first start and last end within its window; the
    latencies before and after it counted from its last piece's end or to its first piece's start."""
    m = model.m
    pieces: dict[str, list[TaskVars]] = {}
    for tv in model.tv.values():
        if tv.task.piece is not None:
            pieces.setdefault(tv.task.piece[0], []).append(tv)
    first, last = {}, {}
    for name, group in pieces.items():
        t = model.mission.surveys[name]
        on = group[0].present
        for tv in group[1:]:
            m.add(tv.present == on).only_enforce_if(model.guard(f"survey '{name}': all its pieces or none"))
        first[name] = m.new_int_var(0, model.horizon, f"first[{name}]")
        last[name] = m.new_int_var(0, model.horizon, f"last[{name}]")
        m.add_min_equality(first[name], [tv.start for tv in group])
        m.add_max_equality(last[name], [tv.end for tv in group])
        w = t.window
        if w.start:
            g = model.guard(f"task '{name}' window.start [{w.start[0]:g}, {w.start[1]:g}]")
            m.add(first[name] >= model.up(w.start[0])).only_enforce_if([on, *g])
            m.add(first[name] <= model.down(w.start[1])).only_enforce_if([on, *g])
        if w.end:
            g = model.guard(f"task '{name}' window.end [{w.end[0]:g}, {w.end[1]:g}]")
            m.add(last[name] >= model.up(w.end[0])).only_enforce_if([on, *g])
            m.add(last[name] <= model.down(w.end[1])).only_enforce_if([on, *g])
    # latencies: a piece's `after` names every piece of a survey it follows (and the pieces of a survey
    # carry none of their task's own), so they are added here, once per pair of tasks
    followers = [
        (tv.task.name, tv.start, tv.present, tv.task.after) for tv in model.tv.values() if tv.task.piece is None
    ]
    followers += [
        (n, first[n], g[0].present, tuple(dict.fromkeys(a for tv in g for a in tv.task.after)))
        for n, g in pieces.items()
    ]
    for name, start, on, after in followers:
        before: dict[str, tuple] = {}
        for a in after:
            p = model.tv[a]
            if p.task.piece is not None:
                survey = p.task.piece[0]
                before[survey] = (model.mission.surveys[survey].max_latency, last[survey], pieces[survey][0].present)
            elif name in pieces:  # a point task before a survey (one before a point task: model._precedence)
                before[a] = (p.task.max_latency, p.end, p.present)
        for pred, (lat, end, done) in before.items():
            if lat is not None:
                g = model.guard(f"max_latency {lat:g} s of '{pred}' before '{name}'")
                m.add(start - end <= model.down(lat)).only_enforce_if([done, on, *g])
