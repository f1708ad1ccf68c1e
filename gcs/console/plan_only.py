"""A console backend with no fleet: it plans and replans for real, and says so for everything else."""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

from gcs.console.jobs import Start
from gcs.console.model import ConsoleState, Publish, UploadCallback, initial_state
from gcs.console.planning import Planning
from gcs.console.state_store import StateStore
from missions.model import Mission
from missions.planner import PlannerConfig
from missions.schedule import Schedule

if TYPE_CHECKING:
    from gcs.execution.guided import GotoTarget

_NO_FLEET = "needs a live fleet; this console has none (gcs console plans only, for now)"


class PlanOnlyBackend:
    """Plans `mission` with CP-SAT off the loop (`planning`); fleet actions are logged as unavailable."""

    def __init__(self, mission: Mission, config: PlannerConfig | None = None) -> None:
        self.store = StateStore(initial_state(mission))
        self.planning = Planning(self.store, config)

    def use_plan(self, schedule: Schedule, source: str) -> None:
        self.planning.use_plan(schedule, source)

    @property
    def state(self) -> ConsoleState:
        return self.store.state

    def connect(self, publish: Publish, start: Start | None = None) -> ConsoleState:
        self.store.attach(publish)
        m = self.store.state.mission
        self.store.log(
            "console", f"mission {m.name}: {len(m.tasks)} tasks, {len(m.vehicles)} vehicles; press p to plan"
        )
        return self.store.state

    def faults(self) -> tuple[str, ...]:
        return ()

    def _unavailable(self, action: str) -> None:
        self.store.log("action", f"{action}: {_NO_FLEET}", "warning")

    async def plan(self) -> None:
        await self.planning.plan()

    async def replan(self) -> None:
        await self.planning.replan()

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

    async def goto(self, vehicle: str, target: GotoTarget) -> None:
        self._unavailable("go to")

    def claimants(self) -> list[tuple[str, str, str]]:
        return []

    async def accept_peer(self, vehicle: str, address: str | None) -> None:
        self._unavailable("accept")

    async def approve(self, proposal: str) -> None:
        self._unavailable(f"approve {proposal}")

    async def reject(self, proposal: str) -> tuple[str, ...] | None:
        self._unavailable(f"reject {proposal}")
        return None

    async def set_auto_repair(self, on: bool) -> None:
        self.store.update(
            lambda s: replace(s, auto_repair=on).log(
                "action", f"automatic repair {'on' if on else 'off'} (takes effect with a live fleet)"
            )
        )

    async def inject_fault(self, name: str) -> None:
        self._unavailable(f"inject fault {name}")

    async def close(self) -> None:
        self.store.detach()
