"""Hints: a previous plan (repair), the greedy start or the best plan of a lazy round, as CP-SAT hints."""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING

from missions.schedule import ScheduledTask

if TYPE_CHECKING:
    from missions.planner.model import PlanModel


def hint_tasks(model: PlanModel, tasks: Iterable[ScheduledTask]) -> None:
    """Hint every variable the scheduled tasks decide (absent tasks: not present)."""
    m = model.m
    chosen = {t.task: t for t in tasks}
    for name, tv in model.tv.items():
        st = chosen.get(name)
        m.add_hint(tv.present, st is not None)
        if st is None:
            continue
        m.add_hint(tv.start, model.near(st.start))
        m.add_hint(tv.end, model.near(st.end))
        for i, r in enumerate(tv.task.recipes):
            m.add_hint(tv.recipe_on[i], r.name == st.recipe)
        for (i, vname, service), u in tv.units.items():
            on = tv.task.recipes[i].name == st.recipe
            m.add_hint(u, st.agents.get(vname, {}).get(service, 0) if on else 0)
        for (i, vname), z in tv.takes_part.items():
            m.add_hint(z, tv.task.recipes[i].name == st.recipe and vname in st.agents)
        for vname, x in tv.in_task.items():
            m.add_hint(x, vname in st.agents)
        for i, r in enumerate(tv.task.recipes):
            if r.name == st.recipe:
                m.add_hint(tv.durations[i], model.near(st.end) - model.near(st.start))
    # the travel literals too: a complete hint is taken as a first solution at once
    for a_first, a, b in model.pairs.orders:
        sa, sb = chosen.get(a.task.name), chosen.get(b.task.name)
        m.add_hint(a_first, sa is not None and sb is not None and sa.start <= sb.start)
    for y, a, b, names in model.pairs.shares:
        sa, sb = chosen.get(a.task.name), chosen.get(b.task.name)
        m.add_hint(y, sa is not None and sb is not None and any(n in sa.agents and n in sb.agents for n in names))
    m.add_hint(model.makespan, model.near(max((t.end for t in chosen.values()), default=0.0)))
