"""The console's operator controls on a live fleet: pause, resume, hold / RTL / land / disarm, leave, faults."""

from __future__ import annotations

import asyncio
from collections.abc import Callable, Mapping
from dataclasses import replace
from typing import Any

from gcs.console.live.stage import Stage
from gcs.console.live.wording import record_line
from gcs.console.model import ActionUnavailable, ConsoleActionError
from gcs.execution.records import SafetyDone
from gcs.execution.runner import Runner
from gcs.safety import SafetyCommand, SafetyReport
from gcs.safety_link import FleetSafety


class Controls:
    """Mixed into LiveBackend: the operator's keys while a mission runs or the links are open."""

    def _live_runner(self) -> Runner:
        if self.phase != Stage.RUNNING or self.runner is None or self.runner.snapshot() is None:
            raise ActionUnavailable("no mission is running (s starts one)")
        return self.runner

    async def _operator(self, call: Callable[[Runner], None]) -> None:
        runner = self._live_runner()

        async def on_loop() -> None:
            try:
                call(runner)
            except KeyError as e:
                raise ConsoleActionError(str(e)) from None

        await self._on_runner(on_loop())

    async def pause(self) -> None:
        await self._operator(lambda r: r.pause(None))

    async def resume(self) -> None:
        def carry_on(r: Runner) -> None:
            paused = sorted(r.snapshot().paused)
            if not paused:
                raise ConsoleActionError("nothing is paused")
            r.resume(paused)

        await self._operator(carry_on)

    async def _safety(self, command: SafetyCommand, vehicle: str | None, *, force: bool = False) -> None:
        """Hold / RTL / land / disarm through the runner while one runs (the plan stops counting on those
        vehicles), straight over the links otherwise: before an upload, after an abort, a failure or the end."""
        if self._loop is None or self._closed:
            raise ConsoleActionError("the console is closing")
        await asyncio.to_thread(self._links_ready.wait, 10.0)
        if not self.links:
            raise ConsoleActionError("no link is open (see the log)")

        async def on_loop() -> tuple[SafetyReport, bool]:
            runner, task = self.runner, self._task
            if runner is not None and task is not None and not task.done():
                return await runner.safety_command(command, vehicle, force=force, why="console"), True
            return await self._fleet_safety().command(command, vehicle, force=force, why="console"), False

        try:
            report, recorded = await self._on_runner(on_loop())
        except KeyError as e:
            raise ConsoleActionError(str(e.args[0])) from None
        if not recorded:  # the runner's safety record is logged from its record
            line = record_line(SafetyDone.of(0.0, report.to_json()))
            self._log(*line)

    def _fleet_safety(self) -> FleetSafety:
        def teams() -> Mapping[str, Any]:
            h = self._state.hierarchy
            return getattr(h, "subteams", {}) if h is not None else {}

        return FleetSafety(self._state.mission, self.links, subteams=teams)

    async def hold(self, vehicle: str | None) -> None:
        await self._safety("hold", vehicle)

    async def rtl(self, vehicle: str | None) -> None:
        await self._safety("rtl", vehicle)

    async def land(self, vehicle: str | None) -> None:
        await self._safety("land", vehicle)

    async def disarm(self, vehicle: str | None, *, force: bool = False) -> None:
        await self._safety("disarm", vehicle, force=force)

    async def leave(self) -> None:
        """Before quitting: stop the run (it commands nothing more), then make every armed vehicle safe."""
        if self._loop is None or self._closed:
            return

        async def on_loop() -> SafetyReport | None:
            await self._drop_run()
            safety = self._fleet_safety()
            armed = safety.armed()
            return await safety.leave(armed, "the console quits") if armed else None

        report = await self._on_runner(on_loop())
        if report is not None:
            self._log(*record_line(SafetyDone.of(0.0, report.to_json())))

    def faults(self) -> tuple[str, ...]:
        return self.fault_source.names() if self.fault_source is not None else ()

    async def inject_fault(self, name: str) -> None:
        if self.fault_source is None:
            raise ActionUnavailable("no simulated fleet here: faults are injected in `gcs demo`")
        try:
            text = await asyncio.to_thread(self.fault_source.inject, name, self._state)
        except ValueError as e:  # the stub's own refusals (StubConfigError)
            raise ConsoleActionError(f"fault {name}: {e}") from None
        injected = self.fault_source.injected()
        self._update(lambda s: replace(s, faults_injected=injected).log("fault", text, "warning"))
