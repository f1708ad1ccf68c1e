"""A console backend with no fleet: it plans and replans for real, and says so for everything else."""

from __future__ import annotations

import asyncio
import time
from dataclasses import replace
from typing import Any

from gcs.console.model import ConsoleState, Publish, UploadCallback, initial_state
from gcs.fleetplan import prepare
from missions.errors import ElaiaError, PlanningError
from missions.model import Mission
from missions.net.hierarchy import team_plan
from missions.plan_check import ensure_fits
from missions.planner import PlannerConfig, plan
from missions.schedule import Schedule
from vehicles.items import MissionItem

_NO_FLEET = "needs a live fleet; this console has none (gcs console plans only, for now)"


class PlanOnlyBackend:
    """Plans `mission` with CP-SAT in a worker thread; fleet actions are logged as unavailable."""

    def __init__(self, mission: Mission, config: PlannerConfig | None = None) -> None:
        self._config = config or PlannerConfig()
        self._state = initial_state(mission)
        self._publish: Publish = lambda _state: None
        self._saved: tuple[Schedule, str] | None = None  # a plan file's schedule (--plan), and the file

    def use_plan(self, schedule: Schedule, source: str) -> None:
        """Show this saved plan (checked against the mission, PlanMismatchError if it does not fit)
        instead of solving when asked to plan: the plan the operator reviewed is the one uploaded."""
        self._saved = (ensure_fits(self._state.mission, schedule, plan_source=source), source)

    @property
    def state(self) -> ConsoleState:
        return self._state

    def connect(self, publish: Publish) -> ConsoleState:
        self._publish = publish
        self._set(
            self._state.log(
                "console",
                f"mission {self._state.mission.name}: "
                f"{len(self._state.mission.tasks)} tasks, {len(self._state.mission.vehicles)} vehicles; "
                "press p to plan",
            )
        )
        return self._state

    def faults(self) -> tuple[str, ...]:
        return ()

    def _set(self, state: ConsoleState) -> None:
        self._state = state
        self._publish(state)

    def _unavailable(self, action: str) -> None:
        self._set(self._state.log("action", f"{action}: {_NO_FLEET}", "warning"))

    async def plan(self) -> None:
        if self._saved is not None:
            await self._show_saved(*self._saved)
            return
        await self._solve("plan", hint=None)

    async def _show_saved(self, schedule: Schedule, source: str) -> None:
        net, tp, items, problem = await asyncio.to_thread(_built, self._state.mission, schedule)
        dropped = f", dropped {', '.join(schedule.dropped)}" if schedule.dropped else ""
        text = (
            f"from {source}: {schedule.status}, objective {schedule.objective:g}, makespan "
            f"{schedule.makespan:g} s, {len(schedule.tasks)} tasks{dropped} (checked against the file)"
        )
        state = replace(
            self._state,
            schedule=schedule,
            net=net,
            hierarchy=tp,
            items=items,
            activity=None,
            marking=dict(net.initial) if net is not None else None,
            late_tasks=frozenset(),
            done_tasks=frozenset(),
        ).log("plan", text)
        if problem:
            state = state.log("plan", f"team plan or items not built ({problem}); tasks shown by subteam", "warning")
        self._set(state)

    async def replan(self) -> None:
        await self._solve("replan", hint=self._state.schedule)

    async def _solve(self, label: str, *, hint: Schedule | None) -> None:
        loop = asyncio.get_running_loop()
        started = time.perf_counter()

        def improved(seconds: float, objective: float) -> None:
            # called on the solver's thread: hand the figure to the loop, which owns the state
            loop.call_soon_threadsafe(self._activity, f"{label}: solving… {seconds:.2f} s, objective {objective:g}")

        config = replace(self._config, on_solution=improved)
        self._set(replace(self._state, activity=f"{label}: solving…"))
        try:
            schedule, net, tp, items, problem = await asyncio.to_thread(_solve, self._state.mission, config, hint)
        except PlanningError as e:
            self._set(replace(self._state, activity=None).log(label, f"{e.title}: {e}", "error"))
            return
        seconds = time.perf_counter() - started
        dropped = f", dropped {', '.join(schedule.dropped)}" if schedule.dropped else ""
        text = (
            f"{schedule.status}, objective {schedule.objective:g}, makespan {schedule.makespan:g} s, "
            f"{len(schedule.tasks)} tasks{dropped} ({seconds:.2f} s)"
        )
        state = replace(
            self._state,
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
        self._set(state)

    def _activity(self, text: str) -> None:
        if self._state.activity is not None:  # a late callback after the solve ended changes nothing
            self._set(replace(self._state, activity=text))

    async def upload(self, progress: UploadCallback) -> None:
        self._unavailable("upload")

    async def start(self) -> None:
        self._unavailable("start")

    async def pause(self) -> None:
        self._unavailable("pause")

    async def resume(self) -> None:
        self._unavailable("resume")

    async def hold(self, vehicle: str | None) -> None:
        self._unavailable(f"hold {vehicle or 'all'}")

    async def rtl(self, vehicle: str | None) -> None:
        self._unavailable(f"RTL {vehicle or 'all'}")

    async def land(self, vehicle: str | None) -> None:
        self._unavailable(f"land {vehicle or 'all'}")

    async def disarm(self, vehicle: str | None, *, force: bool = False) -> None:
        self._unavailable(f"{'force-disarm' if force else 'disarm'} {vehicle or 'all'}")

    async def leave(self) -> None:
        return None  # no fleet: nothing to make safe

    async def approve(self, proposal: str) -> None:
        self._unavailable(f"approve {proposal}")

    async def reject(self, proposal: str) -> tuple[str, ...] | None:
        self._unavailable(f"reject {proposal}")
        return None

    async def set_auto_repair(self, on: bool) -> None:
        self._set(
            replace(self._state, auto_repair=on).log(
                "action", f"automatic repair {'on' if on else 'off'} (takes effect with a live fleet)"
            )
        )

    async def inject_fault(self, name: str) -> None:
        self._unavailable(f"inject fault {name}")

    async def close(self) -> None:
        self._publish = lambda _state: None


def _solve(
    mission: Mission, config: PlannerConfig, hint: Schedule | None
) -> tuple[Schedule, Any, Any, dict[str, tuple[MissionItem, ...]], str | None]:
    """Plan, then the plan net, its team plan and every vehicle's items (None and why, when those fail)."""
    schedule = plan(mission, config, hint=hint)
    return (schedule, *_built(mission, schedule))


def _built(mission: Mission, schedule: Schedule) -> tuple[Any, Any, dict[str, tuple[MissionItem, ...]], str | None]:
    """The plan net, its team plan and every vehicle's items of a schedule (None and why, when they fail)."""
    try:
        fleet = prepare(mission, schedule)
        return fleet.net, team_plan(fleet.net), dict(fleet.items), None
    except ElaiaError as e:  # the plan itself is good: show it even if a later stage refuses it
        return None, None, {}, f"{e.title}: {e}"
