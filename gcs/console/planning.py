"""Planning for the console: CP-SAT in `asyncio.to_thread` (the screen stays live), or a saved plan shown."""

from __future__ import annotations

import asyncio
import time
from dataclasses import replace
from typing import Any

from gcs.console.state_store import StateStore
from gcs.fleetplan import prepare
from missions.errors import ElaiaError, PlanningError
from missions.model import Mission
from missions.net.hierarchy import team_plan
from missions.plan_check import ensure_fits
from missions.planner import PlannerConfig, plan
from missions.schedule import Schedule
from vehicles.items import MissionItem


class Planning:
    """Plans and replans the store's mission and shows the result in the store; owns the saved plan."""

    def __init__(self, store: StateStore, config: PlannerConfig | None = None) -> None:
        self.store = store
        self.config = config or PlannerConfig()
        self._saved: tuple[Schedule, str] | None = None  # a plan file's schedule (--plan), and the file

    def use_plan(self, schedule: Schedule, source: str) -> None:
        """Show this saved plan (checked against the mission, PlanMismatchError if it does not fit)
        instead of solving when asked to plan: the plan the operator reviewed is the one uploaded."""
        self._saved = (ensure_fits(self.store.state.mission, schedule, plan_source=source), source)

    async def plan(self) -> None:
        if self._saved is not None:
            await self._show_saved(*self._saved)
            return
        await self._solve("plan", hint=None)

    async def replan(self) -> None:
        await self._solve("replan", hint=self.store.state.schedule)

    async def _show_saved(self, schedule: Schedule, source: str) -> None:
        built = await asyncio.to_thread(_built, self.store.state.mission, schedule)
        self._show("plan", schedule, built, f"from {source}: {_summary(schedule)} (checked against the file)")

    async def _solve(self, label: str, *, hint: Schedule | None) -> None:
        loop = asyncio.get_running_loop()
        started = time.perf_counter()

        def improved(seconds: float, objective: float) -> None:
            # called on the solver's thread: hand the figure to the loop, which owns the state
            loop.call_soon_threadsafe(self._activity, f"{label}: solving… {seconds:.2f} s, objective {objective:g}")

        config = replace(self.config, on_solution=improved)
        self.store.update(lambda s: replace(s, activity=f"{label}: solving…"))
        try:
            schedule = await asyncio.to_thread(plan, self.store.state.mission, config, hint=hint)
            built = await asyncio.to_thread(_built, self.store.state.mission, schedule)
        except PlanningError as e:
            text = f"{e.title}: {e}"
            self.store.update(lambda s: replace(s, activity=None).log(label, text, "error"))
            return
        self._show(label, schedule, built, f"{_summary(schedule)} ({time.perf_counter() - started:.2f} s)")

    def _show(self, label: str, schedule: Schedule, built: _Built, text: str) -> None:
        net, tp, items, problem = built
        state = replace(
            self.store.state,
            schedule=schedule,
            net=net,
            hierarchy=tp,
            items=items,
            activity=None,
            marking=dict(net.initial) if net is not None else None,
            late_tasks=frozenset(),
            done_tasks=frozenset(),
        ).log(label, text)
        if problem:
            state = state.log(label, f"team plan or items not built ({problem}); tasks shown by subteam", "warning")
        self.store.set(state)

    def _activity(self, text: str) -> None:
        if self.store.state.activity is not None:  # a late callback after the solve ended changes nothing
            self.store.update(lambda s: replace(s, activity=text))


_Built = tuple[Any, Any, dict[str, tuple[MissionItem, ...]], str | None]


def _summary(schedule: Schedule) -> str:
    dropped = f", dropped {', '.join(schedule.dropped)}" if schedule.dropped else ""
    return (
        f"{schedule.status}, objective {schedule.objective:g}, makespan {schedule.makespan:g} s, "
        f"{len(schedule.tasks)} tasks{dropped}"
    )


def _built(mission: Mission, schedule: Schedule) -> _Built:
    """The plan net, its team plan and every vehicle's items of a schedule (None and why, when they fail)."""
    try:
        fleet = prepare(mission, schedule)
        return fleet.net, team_plan(fleet.net), dict(fleet.items), None
    except ElaiaError as e:  # the plan itself is good: show it even if a later stage refuses it
        return None, None, {}, f"{e.title}: {e}"
