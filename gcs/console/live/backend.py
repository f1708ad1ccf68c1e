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
import time
from collections.abc import Callable, Coroutine, Mapping
from dataclasses import replace
from enum import StrEnum
from pathlib import Path
from typing import Any

from gcs.console.live.bridge import FaultSource, Mailbox
from gcs.console.live.wording import record_line, repair_summary
from gcs.console.model import (
    ActionUnavailable,
    ConsoleActionError,
    ConsoleState,
    EventRow,
    Publish,
    RepairProposal,
    Severity,
    UploadCallback,
    UploadProgress,
    VehicleMessage,
    VehicleRow,
    vehicle_messages,
)
from gcs.console.plan_only import PlanOnlyBackend
from gcs.execution.controller import ControlConfig
from gcs.execution.monitor import MonitorConfig
from gcs.execution.runner import RunConfig, Runner
from gcs.fleetplan import FleetPlan, fence_and_rally
from gcs.links import open_fleet_links
from gcs.safety import SafetyCommand, SafetyReport
from gcs.safety_link import FleetSafety
from missions.errors import ElaiaError
from missions.model import Mission
from missions.planner import PlannerConfig
from missions.repair import RepairResult
from missions.schedule import Schedule
from vehicles.link import Link, ProtocolTimeouts, SigningKey


class Stage(StrEnum):
    """Where the console's mission is: idle (planned), uploading, on board, running, finished."""

    IDLE = "idle"
    UPLOADING = "uploading"
    ON_BOARD = "on_board"
    RUNNING = "running"
    FINISHED = "finished"


REFRESH_S = 0.5  # the fleet table, items and marking are read this often (and after every record)
CLOSE_S = 15.0  # wall seconds the runner loop gets to cancel the run and close its links


class LiveBackend(PlanOnlyBackend):
    """A ConsoleBackend over the mission's links: `plan` (PlanOnlyBackend's solve), `upload` (a Runner
    that waits with its plan on board), `start` (the same Runner goes on), then repairs for approval."""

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
    ) -> None:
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

    async def _refresh_forever(self) -> None:
        while True:
            self._refresh()
            await asyncio.sleep(REFRESH_S)

    def _refresh(self) -> None:
        """Read the link registries and the controller (on the runner loop, which owns them)."""
        mission = self._state.mission
        rows = []
        for name, v in mission.vehicles.items():
            link = self.links.get(v.link)
            st = link.registry.get(v.sysid) if link is not None else None
            if st is None:
                rows.append(replace(VehicleRow.planned(mission, name), link_up=None if link is None else True))
            else:
                up = link.transport is not None and not link.transport.closed
                rows.append(VehicleRow.from_state(mission, name, st, link_now=link.now(), link_up=up))
        changes: dict[str, Any] = {}
        runner = self.runner
        heard: list[VehicleMessage] = []
        for url, link in self.links.items():  # STATUSTEXTs: the messages pane and the log
            texts = link.registry.texts(self._texts_seen.get(url, 0))
            if texts:
                self._texts_seen[url] = link.registry.texts_heard
                names = {v.sysid: n for n, v in mission.vehicles.items() if v.link == url}
                heard += vehicle_messages(
                    texts,
                    names,
                    link_now=link.now(),
                    wall_now=time.time(),
                    mission_now=runner.now() if runner is not None and runner.live else None,
                    time_scale=self.config.time_scale,
                )
        if self.fault_source is not None:  # scheduled faults are injected on the runner's records
            changes["faults_injected"] = self.fault_source.injected()
        snap = runner.snapshot() if runner is not None else None
        if snap is not None:
            plan = snap.plan
            changes.update(current_item=dict(snap.current), done_tasks=snap.done, marking=snap.marking(), now=snap.now)
            if self._state.schedule is not plan.fleet.schedule:
                try:
                    team = plan.team
                except ElaiaError:
                    team = None
                changes.update(schedule=plan.fleet.schedule, net=plan.net, hierarchy=team, items=dict(plan.items))
        self._update(lambda s: replace(s.with_vehicles(rows).heard(heard), **changes))

    def _emit(self, record: dict[str, Any]) -> None:
        """The Runner's sink (runner thread): a log line, and what the record changes."""
        if self.on_record is not None:
            self.on_record(record)
        live = self.runner is not None and self.runner.live
        line = record_line(record)
        resolved = self._resolved_proposal(record)

        def change(s: ConsoleState) -> ConsoleState:
            kind = record.get("type")
            if kind == "upload" and record.get("vehicle"):
                n = int(record.get("items") or 0)
                up = UploadProgress(done=n if record.get("ok") else 0, total=n, failed=record.get("error"))
                s = replace(s, uploads={**s.uploads, record["vehicle"]: up})
            elif kind == "event" and record.get("kind") == "late" and record.get("task"):
                s = replace(s, late_tasks=s.late_tasks | {record["task"]})
            elif kind == "event" and record.get("kind") == "road_blocked" and record.get("road"):
                road = tuple(record["road"])
                if road not in s.blocked:
                    s = replace(s, blocked=(*s.blocked, road))
            elif kind in ("approved", "rejected"):
                pid, status = f"r{record.get('id')}", kind
                s = replace(s, proposals=tuple(replace(p, status=status) if p.id == pid else p for p in s.proposals))
            if resolved is not None:
                s = replace(
                    s,
                    proposals=tuple(
                        replace(resolved, status=p.status) if p.id == resolved.id else p for p in s.proposals
                    ),
                )
            if kind in ("repair_request", "replan_request"):
                s = replace(s, activity="repairing…" if kind == "repair_request" else "re-planning…")
            elif kind in ("repair", "repair_failed", "contingency", "plan", "replan_failed", "finished"):
                s = replace(s, activity=None)
            if line is not None:
                t = record.get("time") if live else None
                s = replace(s, events=(*s.events, EventRow(time=t, kind=line[0], text=line[1], severity=line[2])))
            return s

        self._update(change)
        self._refresh()
        if self.fault_source is not None:
            note = self.fault_source.on_record(record, self._state)
            if note:
                self._log("fault", note, "warning")

    def _resolved_proposal(self, record: dict[str, Any]) -> RepairProposal | None:
        """A repair solved again after its approval: the proposal as it now stands (runner thread)."""
        pid = f"r{record.get('id')}"
        if record.get("type") != "repair" or not any(p.id == pid for p in self._state.proposals):
            return None
        snap = self.runner.snapshot() if self.runner is not None else None
        if snap is None or snap.proposal is None:
            return None
        return self._proposal(pid, snap.plan.fleet.schedule, snap.proposal)

    @staticmethod
    def _proposal(pid: str, before: Schedule, result: RepairResult) -> RepairProposal:
        return RepairProposal(
            id=pid,
            summary=repair_summary(before, result),
            tasks_changed=tuple(result.changed_tasks),
            vehicles_changed=tuple(result.changed_vehicles),
            objective_before=before.objective,
            objective_after=result.schedule.objective,
        )

    def _upload_progress(self, vehicle: str, done: int, total: int) -> None:
        self._update(lambda s: replace(s, uploads={**s.uploads, vehicle: UploadProgress(done=done, total=total)}))

    async def _decide(self, info: dict[str, Any]) -> bool:
        """The Runner asks whether to adopt a repair (runner loop): a proposal the operator answers."""
        event = info["event"]
        pid = f"r{event}"
        snap = self.runner.snapshot()
        result, before = snap.proposal, snap.plan.fleet.schedule
        proposal = RepairProposal(id=pid, summary=f"event {event}: keep the plan", status="pending")
        if result is not None:
            proposal = self._proposal(pid, before, result)
        if self._state.auto_repair:
            self._update(
                lambda s: replace(s, proposals=(*s.proposals, replace(proposal, status="approved"))).log(
                    "repair", f"repair {pid} adopted automatically: {proposal.summary}"
                )
            )
            return True
        answer = asyncio.get_running_loop().create_future()
        self._decisions[pid] = answer
        self._update(
            lambda s: replace(s, proposals=(*s.proposals, proposal)).log(
                "repair", f"repair {pid} proposed: {proposal.summary} (a approve, x reject)", "warning"
            )
        )
        return await answer

    async def _answer(self, pid: str | None, ok: bool) -> list[str]:
        """Answer one waiting proposal (None: all of them); returns the ids answered."""
        ids = [pid] if pid is not None else list(self._decisions)
        done = []
        for i in ids:
            fut = self._decisions.pop(i, None)
            if fut is None:
                raise ConsoleActionError(f"no repair {i} is waiting for a decision")
            if not fut.done():
                fut.set_result(ok)
                done.append(i)
        return done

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

    # -- safety: in every state, whenever the links are open ---------------------------------------------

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
            line = record_line({"type": "safety", **report.to_json()})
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
            self._log(*record_line({"type": "safety", **report.to_json()}))

    async def approve(self, proposal: str) -> None:
        await self._on_runner(self._answer(proposal, True))
        self._log("repair", f"repair {proposal} approved: adopting it")

    async def reject(self, proposal: str) -> tuple[str, ...]:
        async def on_loop() -> tuple[str, ...]:
            snap = self.runner.snapshot() if self.runner is not None else None
            holding = tuple(sorted(snap.halted)) if snap is not None else ()
            await self._answer(proposal, False)
            return holding

        holding = await self._on_runner(on_loop())
        self._log(
            "repair",
            f"repair {proposal} rejected: {', '.join(holding) or 'no vehicle'} keep holding, "
            "out of the plan (t RTL, l land, d disarm, n replan)",
            "warning",
        )
        return holding

    async def set_auto_repair(self, on: bool) -> None:
        self._update(
            lambda s: replace(s, auto_repair=on).log(
                "action",
                "automatic repair on: repairs are adopted at once"
                if on
                else "automatic repair off: each repair waits for a (approve) or x (reject)",
            )
        )
        if on and self._loop is not None:
            for pid in await self._on_runner(self._answer(None, True)):
                self._log("repair", f"repair {pid} approved (automatic repair)")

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
