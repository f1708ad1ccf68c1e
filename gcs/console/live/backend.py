"""The console's live backend: plan, upload, start, watch and repair a real fleet through the execution Runner.

One event loop: everything here runs on the loop of whoever connects it (the Textual app, or `gcs demo
--headless`). The links, the telemetry, the fault feed and the run are jobs on that loop (Textual workers in
the app); CP-SAT and a fault source that blocks run in `asyncio.to_thread`. A facade over parts that each
own their state: the store (the ConsoleState), planning, the links, the run (the Runner and the stage), the
proposals, the controls, the fault feed, the telemetry and the record log."""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

from gcs.console.jobs import Jobs, Start
from gcs.console.live.controls import Controls
from gcs.console.live.faults import FaultFeed, FaultSource
from gcs.console.live.fleet_links import FleetLinks
from gcs.console.live.mission_run import MissionRun
from gcs.console.live.proposals import Proposals
from gcs.console.live.record_log import RecordLog
from gcs.console.live.stage import Stage
from gcs.console.live.telemetry import Telemetry
from gcs.console.model import ConsoleState, Publish, UploadCallback, initial_state
from gcs.console.planning import Planning
from gcs.console.state_store import StateStore
from gcs.execution.controller import ControlConfig
from gcs.execution.guided import GotoTarget
from gcs.execution.monitor import MonitorConfig
from gcs.execution.runner import RunConfig, Runner
from missions.model import Mission
from missions.planner import PlannerConfig
from missions.schedule import Schedule
from vehicles.link import ProtocolTimeouts, SigningKey

__all__ = ["LiveBackend", "Stage"]

log = logging.getLogger(__name__)

# at most one state shown per this many wall seconds: each costs the screen a redraw on the loop the run
# shares, and at --time-scale 20 a copter armed on the ground disarms itself 0.5 wall s after arming
SHOW_EVERY_S = 0.25


class LiveBackend:
    """A ConsoleBackend over the mission's links: `plan` (planning), `upload` (a Runner that waits with its
    plan on board), `start` (the same Runner goes on), then repairs for approval. Each call goes to one part."""

    def __init__(
        self,
        mission_path: str | Path,
        mission: Mission,
        *,
        time_scale: float = 1.0,
        planner_config: PlannerConfig | None = None,
        monitor: MonitorConfig | None = None,
        wait: float = 15.0,
        ready: float = 120.0,
        timeouts: ProtocolTimeouts | None = None,
        tlog_dir: str | None = None,
        max_seconds: float | None = None,
        faults: FaultSource | None = None,
        on_record: Callable[[dict[str, Any]], None] | None = None,
        auto_repair: bool = False,
        signing_key: SigningKey | None = None,
        outs: tuple[str, ...] = (),
    ) -> None:
        """`outs`: --out URLs, other ground stations the run forwards every vehicle's traffic to."""
        self.store = store = StateStore(replace(initial_state(mission), auto_repair=auto_repair), every=SHOW_EVERY_S)
        self.planning = Planning(store, planner_config)
        self.config = RunConfig(
            time_scale=time_scale,
            planner=self.planning.config,
            wait=wait,
            ready=ready,
            tlog_dir=tlog_dir,
            timeouts=timeouts or ProtocolTimeouts(),
            max_seconds=max_seconds,
            control=ControlConfig(monitor=monitor or MonitorConfig(), approve=True),
            signing_key=signing_key,
            outs=outs,
        )
        self.fault_source = faults
        self.jobs = Jobs(lambda name, e: store.log(name, f"stopped by an error of the GCS: {e!r}", "error"))
        self.fleet_links = FleetLinks(store, self.config)
        self.fault_feed = FaultFeed(store, self.jobs, faults)
        self.proposals = Proposals(store, lambda: self.run.runner)
        self.telemetry = Telemetry(
            store, self.fleet_links.links, lambda: self.run.runner, self.fault_feed.injected, time_scale
        )
        self.record_log = RecordLog(
            store,
            live=lambda: self.run.runner is not None and self.run.runner.live,
            resolved=self.proposals.resolved,
            refresh=self.telemetry.refresh,
            faults=self.fault_feed.on_record,
            on_record=on_record,
        )
        self.run = MissionRun(
            store,
            self.fleet_links,
            self.jobs,
            self.config,
            str(mission_path),
            emit=self.record_log.emit,
            decide=self.proposals.decide,
            forget_answers=self.proposals.forget,
        )
        self.controls = Controls(store, self.run, self.fleet_links)
        self._connected = False
        self._closed = False

    # -- what the app and the tests read --------------------------------------------------------------

    @property
    def state(self) -> ConsoleState:
        return self.store.state

    @property
    def phase(self) -> Stage:
        return self.run.stage

    @property
    def runner(self) -> Runner | None:
        return self.run.runner

    @property
    def closed(self) -> bool:
        return self._closed

    def use_plan(self, schedule: Schedule, source: str) -> None:
        self.planning.use_plan(schedule, source)

    def faults(self) -> tuple[str, ...]:
        return self.fault_feed.names()

    # -- life cycle -------------------------------------------------------------------------------------

    def connect(self, publish: Publish, start: Start | None = None) -> ConsoleState:
        """Show the state to `publish` and open the links; `start` starts the jobs (the app's workers)."""
        if start is not None:
            self.jobs.use(start)
        self.store.attach(publish)
        m = self.store.state.mission
        links = ", ".join(sorted({v.link for v in m.vehicles.values()}))
        self.store.log(
            "console",
            f"mission {m.name}: {len(m.tasks)} tasks, {len(m.vehicles)} "
            f"vehicles on {links}; p plan, u upload, s start"
            + (", f inject a fault" if self.fault_source is not None else "")
            + ", ? keys",
        )
        self._connected = True
        self.jobs.spawn(self._watch(), "links")
        return self.store.state

    async def _watch(self) -> None:
        await self.fleet_links.open()
        await self.telemetry.forever()

    async def close(self) -> None:
        """Stop the run (vehicles carry on with what they hold), every job, and close the links."""
        if self._closed:
            return
        self._closed = True
        await self.run.drop()
        await self.jobs.stop()
        await self.fleet_links.close()
        self.store.detach()

    def shutdown(self) -> None:
        """For a `with` block around the app: the app closes the backend when it unmounts (scripts await
        `close`), so nothing is left open here; a backend connected but never closed is said in the log."""
        if self._connected and not self._closed:
            log.warning("the console backend was not closed: its links close with the process")
        self._closed = True

    # -- the operator's actions -----------------------------------------------------------------------

    async def plan(self) -> None:
        self.run.not_running("replan (n) re-plans what is left of it")
        await self.run.forget()
        await self.planning.plan()

    async def replan(self) -> None:
        if self.run.stage == Stage.RUNNING:
            await self.run.replan()
            return
        self.run.not_running("")
        await self.run.forget()
        await self.planning.replan()

    async def upload(self, progress: UploadCallback) -> None:
        await self.run.upload()
        for v, up in sorted(self.store.state.uploads.items()):
            progress(v, up.done, up.total)

    async def start(self) -> None:
        await self.run.start()

    async def wait_finished(self, timeout: float | None = None) -> str:
        return await self.run.wait_finished(timeout)

    async def pause(self) -> None:
        await self.controls.pause()

    async def resume(self) -> None:
        await self.controls.resume()

    async def hold(self, vehicle: str | None) -> None:
        await self.controls.safety("hold", vehicle)

    async def rtl(self, vehicle: str | None) -> None:
        await self.controls.safety("rtl", vehicle)

    async def land(self, vehicle: str | None) -> None:
        await self.controls.safety("land", vehicle)

    async def disarm(self, vehicle: str | None, *, force: bool = False) -> None:
        await self.controls.safety("disarm", vehicle, force=force)

    async def goto(self, vehicle: str, target: GotoTarget) -> None:
        await self.controls.goto(vehicle, target)

    def claimants(self) -> list[tuple[str, str, str]]:
        return self.controls.claimants()

    async def accept_peer(self, vehicle: str, address: str | None) -> None:
        await self.controls.accept_peer(vehicle, address)

    async def leave(self) -> None:
        if not self._closed:
            await self.controls.leave()

    async def approve(self, proposal: str) -> None:
        await self.proposals.approve(proposal)

    async def reject(self, proposal: str) -> tuple[str, ...]:
        return await self.proposals.reject(proposal)

    async def set_auto_repair(self, on: bool) -> None:
        await self.proposals.set_auto_repair(on)

    async def inject_fault(self, name: str) -> None:
        await self.fault_feed.inject(name)
