"""The operator's controls on a live fleet: pause and resume the run; hold / RTL / land / disarm, through
the runner while one runs (the plan stops counting on those vehicles), straight over the links otherwise;
and leaving, which makes every armed vehicle safe before the console quits."""

from __future__ import annotations

from gcs.console.live.fleet_links import FleetLinks
from gcs.console.live.mission_run import MissionRun
from gcs.console.live.wording import record_line
from gcs.console.model import ConsoleActionError
from gcs.console.state_store import StateStore
from gcs.execution.guided import GotoError, GotoTarget
from gcs.execution.records import SafetyDone
from gcs.safety import SafetyCommand, SafetyReport
from vehicles.link import LinkError


class Controls:
    """The keys that act on vehicles; holds no state of its own, only its ports (the run, the links, the log)."""

    def __init__(self, store: StateStore, run: MissionRun, links: FleetLinks) -> None:
        self.store, self.run, self.links = store, run, links

    async def pause(self) -> None:
        runner = self.run.live_runner()
        try:
            runner.pause(None)
        except KeyError as e:
            raise ConsoleActionError(str(e)) from None

    async def resume(self) -> None:
        runner = self.run.live_runner()
        snap = runner.snapshot()
        paused = sorted(snap.paused) if snap is not None else []
        if not paused:
            raise ConsoleActionError("nothing is paused")
        try:
            runner.resume(paused)
        except KeyError as e:
            raise ConsoleActionError(str(e)) from None

    async def safety(self, command: SafetyCommand, vehicle: str | None, *, force: bool = False) -> None:
        """`command` for `vehicle` (None: every vehicle); the runner's safety record is logged from its record."""
        await self.links.ready()
        runner = self.run.active()
        try:
            if runner is not None:
                await runner.safety_command(command, vehicle, force=force, why="console")
                return
            report = await self.links.safety().command(command, vehicle, force=force, why="console")
        except KeyError as e:
            raise ConsoleActionError(str(e.args[0])) from None
        self._said(report)

    async def goto(self, vehicle: str, target: GotoTarget) -> None:
        """Guide one vehicle (gcs.execution.guided) while the mission runs; its record says how it went."""
        runner = self.run.live_runner()
        try:
            await runner.goto(vehicle, target)
        except KeyError as e:
            raise ConsoleActionError(str(e.args[0])) from None
        except GotoError as e:
            raise ConsoleActionError(str(e)) from None

    def claimants(self) -> list[tuple[str, str, str]]:
        """(vehicle, bound address, claimant) of every vehicle whose first upload waits for the operator."""
        runner = self.run.active()
        return runner.claimants() if runner is not None else []

    async def accept_peer(self, vehicle: str, address: str | None) -> None:
        """The operator's answer to a conflict: the same runner call as `gcs run`'s `accept NAME [HOST:PORT]`."""
        runner = self.run.active()
        if runner is None:
            raise ConsoleActionError("no run: no conflict to answer")
        try:
            said = runner.accept_peer(vehicle, address)
        except (KeyError, LinkError) as e:
            raise ConsoleActionError(str(e.args[0]) if isinstance(e, KeyError) else str(e)) from None
        self.store.log("accept", said)

    async def leave(self) -> None:
        """Before quitting: stop the run (it commands nothing more), then make every armed vehicle safe."""
        await self.run.drop()
        safety = self.links.safety()
        armed = safety.armed()
        if armed:
            self._said(await safety.leave(armed, "the console quits"))

    def _said(self, report: SafetyReport) -> None:
        line = record_line(SafetyDone.of(0.0, report.to_json()))
        if line is not None:
            self.store.log(*line)
