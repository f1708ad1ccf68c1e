"""The asyncio edge of execution: wires the sans-IO controller to `vehicles.link`, the journal and the output.

    runner = Runner(mission, fleet, RunConfig(time_scale=20), emit=lambda r: print(r.to_json()))
    status = await runner.run()          # plan uploaded, vehicles started, monitored, repaired, to the end

The console calls `pause`, `resume` and `abort` (one vehicle, a subteam or None for all) while it runs.
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections.abc import Awaitable, Callable, Mapping

from gcs.execution.acting import Acting
from gcs.execution.controller import Controller
from gcs.execution.journal import Journal
from gcs.execution.leave import Leaving
from gcs.execution.listening import Listening, component_services
from gcs.execution.operating import Operating
from gcs.execution.records import RunFinished, RunResumed
from gcs.execution.repair_loop import RepairLoop
from gcs.execution.runconfig import Approver, RunConfig, RunError
from gcs.execution.signals import Action, Record
from gcs.execution.snapshot import RunSnapshot
from gcs.execution.start import StartSequence
from gcs.fleetplan import FleetPlan
from gcs.links import open_fleet_links
from gcs.safety_link import FleetSafety
from missions.errors import ElaiaError
from missions.model import Mission
from vehicles.link import Link

__all__ = ["Approver", "RunConfig", "RunError", "Runner", "component_services"]


class Runner(StartSequence, Listening, Acting, RepairLoop, Leaving, Operating):
    """One mission's execution over its links; `emit` gets every record (gcs.execution.records).

    Over 25 methods by composition: each mixin holds one concept in its own module (start, listening,
    acting, repair_loop, leave, operating); this class holds the state they share and the run's shape."""

    def __init__(
        self,
        mission: Mission,
        fleet: FleetPlan,
        config: RunConfig,
        *,
        emit: Callable[[Record], None],
        journal: Journal | None = None,
        mission_path: str = "",
        approve: Approver | None = None,
        links: Mapping[str, Link] | None = None,
        upload_progress: Callable[[str, int, int], None] | None = None,
        before_start: Callable[[], Awaitable[None]] | None = None,
        clock: Callable[[], float] = time.time,
        wall: Callable[[], float] = time.monotonic,
    ) -> None:
        """`links`: links already open (by URL) to use instead of opening them (the caller closes them);
        `upload_progress(vehicle, acknowledged, total)` during every upload; `before_start` is awaited once
        the first plan is on board, before any vehicle is armed (the console's start key). `clock` is the
        mission clock's source (seconds), `wall` the links' monotonic clock that time-outs are counted in."""
        self.mission, self.config, self.emit, self.journal = mission, config, emit, journal
        self.given_links = dict(links or {})
        self.upload_progress = upload_progress
        self.before_start = before_start
        self.mission_path = mission_path
        self.fleet = fleet
        self.approve_fn = approve
        self.controller: Controller | None = None
        self.links: dict[str, Link] = {}
        self.sysid = {n: v.sysid for n, v in mission.vehicles.items()}
        self.name_of = {(v.link, v.sysid): n for n, v in mission.vehicles.items()}
        self.payloads = {n: component_services(v.services) for n, v in mission.vehicles.items()}
        self.clock, self.wall = clock, wall
        self.epoch = clock()
        self.queues: dict[str, asyncio.Queue] = {}
        self.finished: asyncio.Future | None = None
        self.tasks: list[asyncio.Task] = []
        self.started_wall = wall()
        self.live = False  # observations reach the controller once every vehicle is started
        self.restored: list[Action] = []
        self.restart_clock = False  # a resume whose crashed run had not started the mission clock
        self.onboard: dict[str, str] = {}  # vehicle -> digest of the plan items it holds, verified (start gate)
        self.upload_errors: dict[str, str] = {}  # vehicle -> why its last upload failed
        self.arm_sent: set[str] = set()  # vehicles this run asked to arm
        self.interrupted: str | None = None
        self._body: asyncio.Task | None = None
        self._final: RunFinished | None = None  # the controller's finished record, written last (after _leave)
        self._stopping = False
        self._journaling = False  # records go to the journal once this run has begun (or resumed) it
        self.safety = FleetSafety(mission, self.links, subteams=self._subteams)

    def now(self) -> float:
        """Mission time: wall seconds since the mission epoch, times the time scale."""
        return (self.clock() - self.epoch) * self.config.time_scale

    def snapshot(self) -> RunSnapshot | None:
        """A frozen view of the execution for a front end (call it on the runner's loop); None before the
        controller exists."""
        ctrl = self.controller
        if ctrl is None:
            return None
        p = ctrl.progress
        return RunSnapshot(
            plan=ctrl.plan,
            phase=ctrl.phase,
            current=dict(p.current),
            fired=frozenset(p.fired),
            done=frozenset(p.done),
            paused=frozenset(ctrl.paused),
            halted=frozenset(ctrl.halted),
            proposal=ctrl.pending.result if ctrl.pending is not None else None,
            now=self.now() if self.live else None,
        )

    async def run(self, *, resume: bool = False) -> str:
        """Execute to the end; returns complete, aborted, failed or interrupted (see `interrupt`).

        However the run ends (a failed start, an abort, a failure, an interrupt, an error of the GCS's own),
        every vehicle left armed is made safe before the links close (`_leave`), what was done is a `safety`
        record, and the last record is `finished`. A RunError (e.g. a failed start, status start_failed) is
        raised again after that. Cancelling `run()` itself (the console dropping a run) does none of this:
        the caller decides what becomes of the vehicles.
        """
        loop = asyncio.get_running_loop()
        self.finished = loop.create_future()
        status, why, error = "failed", "", None
        async with contextlib.AsyncExitStack() as stack:
            # updated in place: FleetSafety holds this dict
            self.links.update(
                await open_fleet_links(
                    stack,
                    self.mission,
                    timeouts=self.config.timeouts,
                    tlog_dir=self.config.tlog_dir,
                    signing_key=self.config.signing_key,
                    given=self.given_links,
                )
            )
            self._body = loop.create_task(self._body_run(resume))
            if self.interrupted is not None:
                self._body.cancel()
            try:
                status = await self._body
                why = (self._final.why or "") if self._final is not None else ""
            except asyncio.CancelledError:
                if self.interrupted is None:  # run() itself was cancelled
                    await self._stop_tasks()
                    raise
                status, why = "interrupted", self.interrupted
            except RunError as e:
                status, why, error = ("failed" if self.live else "start_failed"), str(e), e
            except ElaiaError as e:
                status, why, error = "failed", f"{e.title}: {e}", e
            except Exception as e:  # a bug of the GCS's own: the fleet is made safe all the same, then it is raised
                status, why, error = "failed", f"internal error: {type(e).__name__}: {e}", e
            await self._stop_tasks()
            if status == "complete":
                # ArduPilot Rover stays armed in AUTO after "Mission Complete": nothing runs any more
                lost = self.controller.progress.lost
                await self._disarm(
                    [n for n in self.mission.vehicles if n not in lost and self._armed(n)], "the mission ended"
                )
            else:
                await self._leave(f"{status}: {why}" if why else status)
            final = self._final
            if final is None or final.status != status:
                final = RunFinished(time=self.now(), status=status, why=why or None)
            self._record(final)
        if self.journal and self._journaling:  # a run that never began (no vehicle heard) leaves the journal as it was
            self.journal.finish(status)
        if error is not None:
            raise error
        return status

    def interrupt(self, why: str = "interrupted") -> None:
        """Stop the run now (SIGINT, SIGTERM): armed vehicles are made safe, then `run()` returns interrupted."""
        if self.interrupted is None:
            self.interrupted = why
        if self._body is not None and not self._body.done():
            self._body.cancel()

    async def _body_run(self, resume: bool) -> str:
        loop = asyncio.get_running_loop()
        await self._wait_all()
        if resume:
            ctrl, onboard = await self._resume()
            self.onboard.update({v: d for v, d in onboard.items() if d is not None})
        else:
            ctrl = self._fresh()
            onboard = None
        self.controller = ctrl
        if self.journal and not resume:
            self.journal.begin(self.mission_path, self.epoch, self.config.time_scale)
        self._journaling = self.journal is not None
        for v in self.mission.vehicles:
            self.queues[v] = asyncio.Queue()
            self.tasks.append(loop.create_task(self._worker(v)))
        for url, link in self.links.items():
            self.tasks.append(loop.create_task(self._listen(url, link)))
        self._dispatch(ctrl.start(self.now(), onboard))
        await self._drain_uploads()
        if not resume:
            await self._upload_fences()
        if self.before_start is not None and not resume:
            await self.before_start()
        if resume:
            self._dispatch(
                [
                    RunResumed(
                        time=self.now(),
                        version=ctrl.plan.version,
                        fired=len(ctrl.progress.fired),
                        done=sorted(ctrl.progress.done),
                    )
                ]
            )
            self._dispatch(self.restored)
        gated = await self._start_gate(ctrl, resume)
        await self._start_vehicles(resume, skip=set(gated))
        if not resume or self.restart_clock:
            await self._ready_at_start(ctrl, skip=set(gated))
            self.epoch = self.clock()  # mission time 0: every vehicle waits at its start (copters airborne)
            if self.journal:
                self.journal.set_epoch(self.epoch)
        self.live = True
        self._heard_before_live()
        for v, why in gated.items():  # diagnosed once the clock runs: the repair plans without them
            self._dispatch(ctrl.out_of_plan(v, why, self.now()))
        self.tasks.append(loop.create_task(self._ticker()))
        return await self.finished

    async def _stop_tasks(self) -> None:
        self._stopping = True  # no repair is started from now on
        while self.tasks:
            tasks, self.tasks = self.tasks, []
            for t in tasks:
                t.cancel()
            for t in tasks:
                with contextlib.suppress(asyncio.CancelledError, Exception):
                    await t
