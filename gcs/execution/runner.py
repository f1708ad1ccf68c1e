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
from dataclasses import replace

from gcs.execution.acting import Dispatcher, VehicleActions
from gcs.execution.clock import RunClock
from gcs.execution.controller import Controller
from gcs.execution.fleetlinks import FleetLinks
from gcs.execution.guided import GotoTarget, Guiding
from gcs.execution.journal import Journal
from gcs.execution.leave import Safekeeping
from gcs.execution.listening import Listener, component_services
from gcs.execution.outs import open_outs
from gcs.execution.recorder import Recorder
from gcs.execution.records import GuidedGoto, RunFinished, RunResumed, TimeLimit
from gcs.execution.repair_loop import RepairLoop
from gcs.execution.runconfig import Approver, RunConfig, RunError
from gcs.execution.signals import ActionFailed, Observation, Outcome, Record, RunStatus
from gcs.execution.snapshot import RunSnapshot
from gcs.execution.start import StartSequence
from gcs.execution.survey_progress import SurveyProgress
from gcs.fleetplan import FleetPlan
from gcs.forwarding import Forwarding
from gcs.links import open_fleet_links
from gcs.safety import SafetyCommand, SafetyReport
from missions.errors import ElaiaError
from missions.model import Mission
from missions.schedule import Schedule
from vehicles.items import MissionItem
from vehicles.link import Link, LinkError
from vehicles.link.peers import address_text

TICK_S = 0.05  # wall seconds between controller ticks

__all__ = ["Approver", "RunConfig", "RunError", "Runner", "component_services"]


class Runner:
    """One mission's execution over its links; `emit` gets every record (gcs.execution.records).

    It holds the controller and whether it is live (observations reach it once every vehicle is started),
    feeds it and ticks it; the rest is its parts, each owning its state (docs/execution.md): the clock, the
    fleet's links, the recorder, the dispatcher, the vehicle actions, the listener, the safekeeping, the
    repair loop and the start sequence."""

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
        # the monitor counts the heartbeat time-out in mission seconds: it needs the run's scale
        monitor = replace(config.control.monitor, time_scale=config.time_scale)
        config = replace(config, control=replace(config.control, monitor=monitor))
        self.mission, self.config, self.journal = mission, config, journal
        self.given_links = dict(links or {})
        self.before_start = before_start
        self.mission_path = mission_path
        self.controller: Controller | None = None
        self.live = False  # observations reach the controller once every vehicle is started
        self.interrupted: str | None = None
        self.timed_out: str | None = None  # why the start was given up at --max-seconds
        self._body: asyncio.Task[RunStatus] | None = None
        self.forwarding: Forwarding | None = None  # the --out links, while the run has its links open
        self.clock = RunClock(clock, wall, config.time_scale)
        self.fleet_links = FleetLinks(mission)
        self.recorder = Recorder(emit, journal, lambda: self.controller, ended=self.clock.stop)
        self.dispatcher = Dispatcher(self.recorder, repair=lambda req: self.repairs.repair(req))
        dispatch, record, now = self.dispatcher.dispatch, self.recorder.record, self.now
        self.keeper = Safekeeping(
            self.fleet_links,
            record=record,
            dispatch=dispatch,
            controller=lambda: self.controller,
            live=lambda: self.live,
            now=now,
        )
        self.actions = VehicleActions(
            self.fleet_links,
            self.recorder,
            controller=lambda: self.controller,
            feed=self._feed,
            dispatch=dispatch,
            leave=self.keeper.leave,
            live=lambda: self.live,
            now=now,
            verify=config.verify,
            upload_progress=upload_progress,
        )
        self.survey = SurveyProgress(mission, self._survey_plan, record, now)
        self.listener = Listener(self.fleet_links, self._feed, watch=self.survey.saw if self.survey.active else None)
        self.repairs = RepairLoop(
            config.planner,
            config.repair_policy,
            controller=lambda: self.controller,
            dispatch=dispatch,
            record=record,
            now=now,
            approve=approve,
        )
        self.guiding = Guiding(
            self.fleet_links,
            controller=lambda: self.controller,
            live=lambda: self.live,
            dispatch=dispatch,
            record=record,
            now=now,
            replan=self.replan,
            spawn=self.dispatcher.spawn,
        )
        self.starter = StartSequence(
            fleet,
            config,
            self.fleet_links,
            actions=self.actions,
            keeper=self.keeper,
            record=record,
            emit=emit,
            dispatch=dispatch,
            feed=self._feed,
            journal=journal,
            clock=self.clock,
        )

    def now(self) -> float:
        """Mission time: wall seconds since the mission epoch, times the time scale."""
        return self.clock.now()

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
            paused=frozenset(ctrl.stops.paused),
            halted=frozenset(ctrl.stops.halted),
            proposal=ctrl.pending.result if ctrl.pending is not None else None,
            now=self.now() if self.live else None,
        )

    async def run(self, *, resume: bool = False) -> RunStatus:
        """Execute to the end; returns complete, aborted, failed or interrupted (see `interrupt`).

        However the run ends (a failed start, an abort, a failure, an interrupt, an error of the GCS's own),
        every vehicle left armed is made safe before the links close (`_end`), what was done is a `safety`
        record, and the last record is `finished`. A RunError (e.g. a failed start, status start_failed) is
        raised again after that. Cancelling `run()` itself (the console dropping a run) does none of this:
        the caller decides what becomes of the vehicles.
        """
        loop = asyncio.get_running_loop()
        self.dispatcher.finished = loop.create_future()
        status, why = RunStatus.FAILED, ""
        error: Exception | None = None
        async with contextlib.AsyncExitStack() as stack:
            try:
                opened = await open_fleet_links(
                    stack,
                    self.mission,
                    timeouts=self.config.timeouts,
                    tlog_dir=self.config.tlog_dir,
                    signing_key=self.config.signing_key,
                    signing_times=self.config.signing_times,
                    given=self.given_links,
                    connect_wait=self.config.wait,
                )
            except (LinkError, OSError) as e:  # nothing was sent: the run ends here, and says so last
                self.recorder.record(RunFinished(time=self.now(), status=RunStatus.START_FAILED, why=str(e)))
                raise RunError(str(e)) from e
            self.fleet_links.links.update(opened)  # updated in place: FleetSafety holds this dict
            try:
                self.forwarding = await open_outs(
                    stack,
                    self.config.outs,
                    self.fleet_links,
                    record=self.recorder.record,
                    now=self.now,
                    onboard=self.actions.onboard,
                )
            except (LinkError, OSError) as e:
                self.recorder.record(RunFinished(time=self.now(), status=RunStatus.START_FAILED, why=f"--out: {e}"))
                raise RunError(f"--out: {e}") from e
            self._body = loop.create_task(self._body_run(resume))
            if self.interrupted is not None:
                self._body.cancel()
            limit = self.config.max_seconds
            # the ticker holds --max-seconds once the mission clock runs; this, during the start (a start
            # waiting on a vehicle ran 61 s under a 10 s limit)
            timer = None if limit is None else loop.call_later(max(0.0, limit - self.clock.walled()), self._start_limit)
            try:
                status = await self._body
                final = self.recorder.final
                why = (final.why or "") if final is not None else ""
            except asyncio.CancelledError:
                if self.timed_out is None and self.interrupted is None:  # run() itself was cancelled
                    await self.dispatcher.stop()
                    raise
                status, why = (
                    (RunStatus.ABORTED, self.timed_out)
                    if self.timed_out is not None
                    else (RunStatus.INTERRUPTED, self.interrupted or "")
                )
            except RunError as e:
                status, why, error = (RunStatus.FAILED if self.live else RunStatus.START_FAILED), str(e), e
            except ElaiaError as e:
                status, why, error = RunStatus.FAILED, f"{e.title}: {e}", e
            except Exception as e:  # a bug of the GCS's own: the fleet is made safe all the same, then it is raised
                status, why, error = RunStatus.FAILED, f"internal error: {type(e).__name__}: {e}", e
            if timer is not None:
                timer.cancel()
            await self.dispatcher.stop()
            await self._end(status, why)
        if self.journal and self.recorder.journaling:  # a run that never began (no vehicle heard) leaves it as it was
            self.journal.finish(status)
        if error is not None:
            raise error
        return status

    def _start_limit(self) -> None:
        """--max-seconds reached before the mission clock started: the start is given up (made safe, aborted)."""
        limit = self.config.max_seconds
        if self.live or limit is None or self._body is None or self._body.done() or self.interrupted is not None:
            return
        self.timed_out = f"--max-seconds {limit:g} reached during the start sequence"
        self.recorder.record(TimeLimit(time=self.now(), seconds=limit))
        self._body.cancel()

    def interrupt(self, why: str = "interrupted") -> None:
        """Stop the run now (SIGINT, SIGTERM): armed vehicles are made safe, then `run()` returns interrupted."""
        if self.interrupted is None:
            self.interrupted = why
        if self._body is not None and not self._body.done():
            self._body.cancel()

    async def _end(self, status: RunStatus, why: str) -> None:
        """Every vehicle left armed made safe (disarmed after a complete mission), then the finished record."""
        if status == RunStatus.COMPLETE and self.controller is not None:
            # ArduPilot Rover stays armed in AUTO after "Mission Complete": nothing runs any more
            lost = self.controller.progress.lost
            await self.keeper.disarm(
                [n for n in self.mission.vehicles if n not in lost and self.fleet_links.armed(n)], "the mission ended"
            )
        else:
            await self.keeper.leave(f"{status}: {why}" if why else status)
        for rec in self.survey.report() if self.controller is not None else ():
            self.recorder.record(rec)
        final = self.recorder.final
        if final is None or final.status != status:
            final = RunFinished(time=self.now(), status=status, why=why or None)
        self.clock.stop(final.time)
        self.recorder.record(final)

    async def _body_run(self, resume: bool) -> RunStatus:
        start, dispatcher, dispatch = self.starter, self.dispatcher, self.dispatcher.dispatch
        await start.wait_all()
        if resume:
            ctrl, onboard = await start.resume()
            self.actions.onboard.update({v: d for v, d in onboard.items() if d is not None})
        else:
            ctrl = await start.fresh()
            onboard = None
        self.controller = ctrl
        if self.journal and not resume:
            self.journal.begin(self.mission_path, self.clock.epoch, self.config.time_scale)
        self.recorder.journaling = self.journal is not None
        for v in self.mission.vehicles:
            q: asyncio.Queue = asyncio.Queue()
            dispatcher.queues[v] = q
            dispatcher.spawn(self.actions.worker(v, q))
        for url, link in self.fleet_links.links.items():
            dispatcher.spawn(self.listener.listen(url, link))
        dispatch(ctrl.start(self.now(), onboard))
        await dispatcher.drain()
        if not resume:
            await start.upload_fences()
            await start.check_failsafes()
        if self.before_start is not None and not resume:
            await self.before_start()
        if resume:
            dispatch(
                [
                    RunResumed(
                        time=self.now(),
                        version=ctrl.plan.version,
                        fired=len(ctrl.progress.fired),
                        done=sorted(ctrl.progress.done),
                    )
                ]
            )
            dispatch(start.restored)
        gated = await start.gate(ctrl, resume)
        if not resume:
            await start.check_cameras(ctrl)
            await start.ready_to_start(skip=set(gated), timeout=self.config.ready)
        await start.start_vehicles(ctrl, resume, skip=set(gated))
        if not resume or start.restart_clock:
            await start.ready_at_start(ctrl, skip=set(gated))
            epoch = self.clock.start()  # mission time 0: every vehicle waits at its start (copters airborne)
            if self.journal:
                self.journal.set_epoch(epoch)
        self.live = True
        start.heard_before_live()
        for v, why in gated.items():  # diagnosed once the clock runs: the repair plans without them
            dispatch(ctrl.operator.out_of_plan(v, why, self.now()))
        dispatcher.spawn(self._ticker())
        assert dispatcher.finished is not None
        return RunStatus(await dispatcher.finished)

    def _survey_plan(self) -> tuple[Schedule, Mapping[str, tuple[MissionItem, ...]]] | None:
        """The schedule and items being executed, for the survey's progress."""
        if self.controller is None:
            return None
        plan = self.controller.plan
        return plan.fleet.schedule, plan.items

    def _feed(self, obs: Observation) -> None:
        if self.controller is None or not (self.live or isinstance(obs, ActionFailed)):
            return
        self.dispatcher.dispatch(self.controller.observe(obs, self.now(), wall=self.clock.wall()))

    async def _ticker(self) -> None:
        while True:
            await asyncio.sleep(TICK_S)
            ctrl = self.controller
            assert ctrl is not None
            self.dispatcher.dispatch(ctrl.tick(self.now(), self.clock.wall()))
            limit = self.config.max_seconds
            if limit is not None and self.clock.walled() > limit and not ctrl.course.ended:
                self.dispatcher.dispatch([TimeLimit(time=self.now(), seconds=limit)])
                self.dispatcher.dispatch(ctrl.operator.abort(None, self.now()))

    # -- what the console and `gcs run`'s stdin call while it runs ----------------------------------

    async def replan(self, why: str = "operator replan", who: str | list[str] | None = None) -> bool:
        """Re-plan from where the execution is what the operator names (tasks, vehicles, subteams) or (None)
        everything left, and adopt it (gcs.execution.repair_loop.RepairLoop.replan)."""
        return await self.repairs.replan(why, who)

    async def safety_command(
        self, command: SafetyCommand, who: str | list[str] | None = None, *, force: bool = False, why: str = "operator"
    ) -> SafetyReport:
        """Hold / RTL / land / disarm for a vehicle, a subteam or all, in any state of the run
        (gcs.execution.leave.Safekeeping.command); KeyError for an unknown name."""
        return await self.keeper.command(command, who, force=force, why=why)

    async def goto(self, name: str, target: GotoTarget) -> GuidedGoto:
        """Guide vehicle `name` to `target` (gcs.execution.guided.Guiding.goto): the plan holds it and a repair
        is proposed; KeyError for an unknown vehicle, GotoError for a target it cannot take."""
        return await self.guiding.goto(name, target)

    def _controller(self) -> Controller:
        ctrl = self.controller
        if ctrl is None:
            raise RunError("the run has no plan yet")
        return ctrl

    def pause(self, who: str | list[str] | None = None) -> None:
        self.dispatcher.dispatch(self._controller().operator.pause(who, self.now()))

    def resume(self, who: str | list[str] | None = None) -> None:
        self.dispatcher.dispatch(self._controller().operator.resume(who, self.now()))

    def abort(self, who: str | list[str] | None = None, how: str | None = None) -> None:
        self.dispatcher.dispatch(self._controller().operator.abort(who, self.now(), how))

    def outcome(self, event: str) -> None:
        """The operator reports a predicted event's outcome."""
        self.dispatcher.dispatch(self._controller().observe(Outcome(event=event), self.now()))

    def conflicts(self) -> list[tuple[str, str]]:
        """(vehicle, what) for every vehicle another address claims: its frames are ignored until accepted."""
        return self.fleet_links.conflicts()

    def claimants(self) -> list[tuple[str, str, str]]:
        """(vehicle, its bound address, the other address claiming it) for every vehicle held in a conflict."""
        out = []
        for v in self.mission.vehicles:
            c = self.fleet_links.conflict(v) if self.mission.vehicles[v].link in self.fleet_links.links else None
            if c is not None:
                out.append((v, address_text(c.bound), address_text(c.claimant)))
        return out

    def accept_peer(self, name: str, address: str | None = None) -> str:
        """The operator's word that vehicle `name` really is at the address now claiming its sysid (a
        reboot on a new UDP port), or at `address` (HOST:PORT); KeyError for an unknown vehicle or a bad
        address, LinkError when no other address claims it."""
        rec = self.fleet_links.accept_peer(name, self.now(), address)
        self.recorder.emit(rec)
        return f"{name} (sysid {rec.sysid}) is now heard at {rec.new or address or 'the address claiming it'}"
