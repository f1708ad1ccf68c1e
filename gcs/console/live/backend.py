"""The console's live backend: plan, upload, start, watch and repair a real fleet through the execution Runner.

Threads: the links, the Runner and a 2 Hz snapshot of the fleet live on an event loop of their own, so
that contingencies solved before the start and repairs never stall the screen; a publisher thread hands
the latest ConsoleState to the app (a newer state replaces one not yet shown); console actions, which
run on the app's loop, reach the runner loop through `run_coroutine_threadsafe`.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
import threading
from collections.abc import Callable, Coroutine
from dataclasses import replace
from pathlib import Path
from typing import Any

from gcs.console.live.bridge import FaultSource, Mailbox
from gcs.console.live.controls import Controls
from gcs.console.live.proposals import Proposals
from gcs.console.live.stage import Stage
from gcs.console.live.watching import Watching
from gcs.console.model import ConsoleActionError, ConsoleState, Publish, Severity, UploadCallback, UploadProgress
from gcs.console.plan_only import PlanOnlyBackend
from gcs.execution.controller import ControlConfig
from gcs.execution.monitor import MonitorConfig
from gcs.execution.runner import RunConfig, Runner
from gcs.fleetplan import FleetPlan, fence_and_rally
from gcs.links import open_fleet_links
from missions.errors import ElaiaError
from missions.model import Mission
from missions.planner import PlannerConfig
from vehicles.link import Link, ProtocolTimeouts, SigningKey

CLOSE_S = 15.0  # wall seconds the runner loop gets to cancel the run and close its links


__all__ = ["LiveBackend", "Stage"]


class LiveBackend(Watching, Proposals, Controls, PlanOnlyBackend):
    """A ConsoleBackend over the mission's links: `plan` (PlanOnlyBackend's solve), `upload` (a Runner
    that waits with its plan on board), `start` (the same Runner goes on), then repairs for approval.

    Over 25 methods by composition: what it shows (watching), proposals and answers (proposals) and the
    operator's controls (controls) are mixins in their own modules; this class holds the threads and runs."""

    def __init__(
        self,
        mission_path: str | Path,
        mission: Mission,
        *,
        time_scale: float = 1.0,
        planner_config: PlannerConfig | None = None,
        monitor: MonitorConfig | None = None,
        wait: float = 15.0,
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
        super().__init__(mission, planner_config)
        self._state = replace(self._state, auto_repair=auto_repair)
        self.mission_path = str(mission_path)
        self.config = RunConfig(
            time_scale=time_scale,
            planner=self._config,
            wait=wait,
            tlog_dir=tlog_dir,
            timeouts=timeouts or ProtocolTimeouts(),
            max_seconds=max_seconds,
            control=ControlConfig(monitor=monitor or MonitorConfig(), approve=True),
            signing_key=signing_key,
            outs=outs,
        )
        self.fault_source = faults
        self.on_record = on_record
        self.links: dict[str, Link] = {}
        self.runner: Runner | None = None
        self.phase = Stage.IDLE
        self._lock = threading.RLock()
        self._mail = Mailbox()
        self._closed = False
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self._publisher: threading.Thread | None = None
        self._stack: contextlib.AsyncExitStack | None = None
        self._task: asyncio.Task | None = None  # the Runner's run(), on the runner loop
        self._go: asyncio.Event | None = None
        self._decisions: dict[str, asyncio.Future] = {}  # proposal id -> the operator's answer (runner loop)
        self._links_ready = threading.Event()
        self._texts_seen: dict[str, int] = {}  # link URL -> the registry's STATUSTEXTs already shown

    # -- state ------------------------------------------------------------------------------------

    def _set(self, state: ConsoleState) -> None:
        with self._lock:
            self._state = state
            self._mail.put(state)

    def _update(self, change: Callable[[ConsoleState], ConsoleState]) -> None:
        with self._lock:
            self._set(change(self._state))

    def _log(self, kind: str, text: str, severity: Severity = "info") -> None:
        self._update(lambda s: s.log(kind, text, severity))

    # -- life cycle ---------------------------------------------------------------------------------

    def connect(self, publish: Publish) -> ConsoleState:
        m = self._state.mission
        links = ", ".join(sorted({v.link for v in m.vehicles.values()}))
        self._state = self._state.log(
            "console",
            f"mission {m.name}: {len(m.tasks)} tasks, {len(m.vehicles)} "
            f"vehicles on {links}; p plan, u upload, s start"
            + (", f inject a fault" if self.fault_source is not None else "")
            + ", ? keys",
        )
        self._publisher = threading.Thread(
            target=self._publish_loop, args=(publish,), name="console-publish", daemon=True
        )
        self._publisher.start()
        self._loop = asyncio.new_event_loop()
        self._thread = threading.Thread(target=self._loop.run_forever, name="console-live", daemon=True)
        self._thread.start()
        asyncio.run_coroutine_threadsafe(self._open_links(), self._loop)
        return self._state

    def _publish_loop(self, publish: Publish) -> None:
        while (state := self._mail.take()) is not None:
            try:
                publish(state)
            except RuntimeError:  # the app has stopped running: nobody to show it to
                return

    async def _open_links(self) -> None:
        self._stack = contextlib.AsyncExitStack()
        try:
            self.links.update(
                await open_fleet_links(
                    self._stack,
                    self._state.mission,
                    timeouts=self.config.timeouts,
                    tlog_dir=self.config.tlog_dir,
                    signing_key=self.config.signing_key,
                    on_error=lambda url, e: self._log("link", f"{url}: cannot open: {e}", "error"),
                    on_open=lambda url: self._log("link", f"{url} open, waiting for heartbeats"),
                )
            )
        finally:
            self._links_ready.set()
        asyncio.get_running_loop().create_task(self._refresh_forever())

    async def close(self) -> None:
        await asyncio.to_thread(self.shutdown)

    def shutdown(self) -> None:
        """Stop the run (vehicles carry on with what they hold), close the links, stop the threads."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
        self._mail.close()
        loop, thread = self._loop, self._thread
        if loop is not None and thread is not None and thread.is_alive():
            with contextlib.suppress(concurrent.futures.TimeoutError, RuntimeError):
                asyncio.run_coroutine_threadsafe(self._stop_everything(), loop).result(CLOSE_S)
            loop.call_soon_threadsafe(loop.stop)
            thread.join(CLOSE_S)
            if not thread.is_alive():
                loop.close()
        if self._publisher is not None:
            self._publisher.join(2.0)  # a daemon: an app gone mid-publish must not hold the exit

    async def _stop_everything(self) -> None:
        await self._drop_run()
        if self._stack is not None:
            await self._stack.aclose()
        rest = [t for t in asyncio.all_tasks() if t is not asyncio.current_task()]
        for task in rest:
            task.cancel()
        await asyncio.gather(*rest, return_exceptions=True)

    # -- the runner loop ------------------------------------------------------------------------------

    async def _on_runner(self, coro: Coroutine[Any, Any, Any]) -> Any:
        """Run `coro` on the runner loop and wait for it here (on the app's loop)."""
        if self._loop is None or self._closed:
            coro.close()
            raise ConsoleActionError("the console is closing")
        return await asyncio.wrap_future(asyncio.run_coroutine_threadsafe(coro, self._loop))

    def _upload_progress(self, vehicle: str, done: int, total: int) -> None:
        self._update(lambda s: replace(s, uploads={**s.uploads, vehicle: UploadProgress(done=done, total=total)}))

    # -- running ---------------------------------------------------------------------------------

    async def _drop_run(self) -> None:
        """Cancel the current run (one not started, or on quit) and wait until it has let go of the links."""
        task, self._task = self._task, None
        if task is not None and not task.done():
            task.cancel()
            await asyncio.gather(task, return_exceptions=True)
        for fut in self._decisions.values():
            fut.cancel()
        self._decisions.clear()

    async def _upload_run(self, fleet: FleetPlan) -> None:
        """A Runner for `fleet`: returns once its plan is on board, where it waits for `_go`."""
        await self._drop_run()
        loop = asyncio.get_running_loop()
        on_board: asyncio.Future = loop.create_future()
        go = self._go = asyncio.Event()

        async def gate() -> None:
            if not on_board.done():
                on_board.set_result(None)
            await go.wait()

        runner = Runner(
            fleet.mission,
            fleet,
            self.config,
            emit=self._emit,
            mission_path=self.mission_path,
            approve=self._decide,
            links=self.links,
            upload_progress=self._upload_progress,
            before_start=gate,
        )
        self.runner = runner
        self.phase = Stage.UPLOADING
        self._task = task = loop.create_task(self._execute(runner))
        await asyncio.wait({on_board, task}, return_when=asyncio.FIRST_COMPLETED)
        if not on_board.done():
            on_board.cancel()
            error = task.exception() if not task.cancelled() else None
            self.phase = Stage.IDLE
            raise ConsoleActionError(f"upload stopped: {error or 'cancelled'}")
        failed = {v: up.failed for v, up in self._state.uploads.items() if up.failed}
        if failed:
            await self._drop_run()
            self.phase = Stage.IDLE
            raise ConsoleActionError(
                "upload failed for "
                + "; ".join(f"{v}: {e}" for v, e in sorted(failed.items()))
                + " — press u to try again"
            )
        self.phase = Stage.ON_BOARD

    async def _execute(self, runner: Runner) -> str:
        try:
            status = await runner.run()
        except ElaiaError as e:
            text = f"{e.title}: {e}"
            self._update(lambda s: replace(s, activity=None).log("run", text, "error"))
            if self.runner is runner:
                self.phase = Stage.FINISHED if runner.live else Stage.IDLE
            raise
        if self.runner is runner:
            self.phase = Stage.FINISHED
        self._log("run", f"mission {status}", "info" if status == "complete" else "error")
        return status

    async def wait_finished(self, timeout: float | None = None) -> str:
        """The status the run ended with (complete, aborted, failed); for scripts and `gcs demo --headless`."""
        task = self._task
        if task is None:
            raise ConsoleActionError("no mission has been started")

        async def ended() -> str:
            return await asyncio.shield(task)

        return await asyncio.wait_for(self._on_runner(ended()), timeout)

    def _fleet(self) -> FleetPlan:
        s = self._state
        if s.schedule is None:
            raise ConsoleActionError("nothing to upload yet: plan first (p)")
        if s.net is None or not s.items:
            raise ConsoleActionError("this plan has no items for the vehicles (see the plan's warning); replan (n)")
        return FleetPlan(
            mission=s.mission, schedule=s.schedule, net=s.net, items=dict(s.items), **fence_and_rally(s.mission)
        )

    def _not_running(self, what: str) -> None:
        if self.phase == Stage.RUNNING:
            raise ConsoleActionError(f"the mission is running: {what}")
        if self.phase == Stage.UPLOADING:
            raise ConsoleActionError("an upload is under way; wait for it to finish")

    # -- actions (the app's loop) ----------------------------------------------------------------------

    async def plan(self) -> None:
        self._not_running("replan (n) re-plans what is left of it")
        await self._forget_upload()
        await super().plan()

    async def replan(self) -> None:
        if self.phase == Stage.RUNNING:
            runner = self.runner
            if not await self._on_runner(runner.replan()):
                raise ConsoleActionError("a repair is under way (or nothing is left to re-plan); try again after it")
            return
        self._not_running("")
        await self._forget_upload()
        await super().replan()

    async def _forget_upload(self) -> None:
        if self.phase in (Stage.ON_BOARD, Stage.FINISHED):
            await self._on_runner(self._drop_run())
            self.runner = None
            self.phase = Stage.IDLE
            self._update(
                lambda s: replace(
                    s,
                    uploads={},
                    proposals=(),
                    late_tasks=frozenset(),
                    done_tasks=frozenset(),
                    blocked=(),
                    now=None,
                    current_item={},
                )
            )

    async def upload(self, progress: UploadCallback) -> None:
        self._not_running("its vehicles get new items from repairs and replans (n)")
        fleet = self._fleet()
        await asyncio.to_thread(self._links_ready.wait, 10.0)
        if not self.links:
            raise ConsoleActionError("no link is open (see the log)")
        self._update(
            lambda s: replace(s, uploads={}, activity="upload: waiting for every vehicle, preparing contingencies…")
        )
        try:
            await self._on_runner(self._upload_run(fleet))
        finally:
            self._update(lambda s: replace(s, activity=None))
        for v, up in sorted(self._state.uploads.items()):
            progress(v, up.done, up.total)
        self._log("upload", "every vehicle has its items on board; press s to start")

    async def start(self) -> None:
        if self.phase == Stage.RUNNING:
            raise ConsoleActionError("the mission is already running")
        if self.phase != Stage.ON_BOARD:
            await self.upload(lambda _v, _d, _t: None)
        self.phase = Stage.RUNNING
        self._log("start", "starting every vehicle (copters take off); the clock starts once all are ready")
        go = self._go
        self._loop.call_soon_threadsafe(go.set)
