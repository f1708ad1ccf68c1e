"""The asyncio edge of execution: wires the sans-IO controller to `vehicles.link`, the journal and the output.

    runner = Runner(mission, fleet, RunConfig(time_scale=20), emit=print_json)
    status = await runner.run()          # plan uploaded, vehicles started, monitored, repaired, to the end

The console calls `pause`, `resume` and `abort` (one vehicle, a subteam or None for all) while it runs.
"""

from __future__ import annotations

import asyncio
import contextlib
import inspect
import re
import time
from collections.abc import Awaitable, Callable, Mapping
from dataclasses import asdict, dataclass, field
from typing import Any, Protocol

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.execution import repairing, resume
from gcs.execution.active import digest
from gcs.execution.controller import ControlConfig, Controller
from gcs.execution.journal import Journal
from gcs.execution.repairing import apply_failure
from gcs.execution.signals import (
    Action,
    ActionFailed,
    BatteryLevel,
    ComponentStatus,
    CurrentSet,
    Finished,
    Heartbeat,
    ItemReached,
    MissionCurrent,
    ModeCommanded,
    Outcome,
    PauseVehicle,
    PositionFix,
    Record,
    RequestRepair,
    SensorsHealth,
    SetCurrent,
    SetMode,
    StatusText,
    Upload,
)
from gcs.execution.snapshot import RunSnapshot
from gcs.fleetplan import FleetPlan, prepare
from gcs.safety import SafetyCommand, SafetyReport
from gcs.safety_link import FleetSafety
from missions.branches import branch_plans
from missions.errors import ElaiaError
from missions.model import Mission
from missions.net.hierarchy import team_plan
from missions.planner import PlannerConfig
from missions.repair import RepairPolicy
from vehicles.firmware import stated_mismatch
from vehicles.geo import to_local
from vehicles.kinds import kind_of
from vehicles.link import (
    CommandRejected,
    Link,
    LinkError,
    ProtocolTimeouts,
    Received,
    SigningKey,
    SigningState,
    open_link,
)

TICK_S = 0.05  # wall seconds between controller ticks
LEAVE_S = 45.0  # wall seconds the run gets to make the fleet safe as it ends (mode changes, disarms)
STALE_APPROVAL_S = 1.0  # mission seconds an approval may take before the approved repair is solved again
NON_PAYLOAD = frozenset({"fly", "drive", "radio", "nav", "move"})
OUTCOME = re.compile(r"\s*outcome:\s*(\S+)", re.IGNORECASE)
BAD_STATES = frozenset({mavlink.MAV_STATE_CRITICAL, mavlink.MAV_STATE_EMERGENCY})


def component_services(services: Mapping[str, int]) -> dict[int, str]:
    """Component id -> payload service, by the MAVLink convention the stub and ArduPilot cameras follow:
    cameras MAV_COMP_ID_CAMERA (100), 101, … in declaration order, a gimbal MAV_COMP_ID_GIMBAL, other
    payloads MAV_COMP_ID_USER1 (25), 26, …."""
    out: dict[int, str] = {}
    cam, user = mavlink.MAV_COMP_ID_CAMERA, mavlink.MAV_COMP_ID_USER1
    for s in services:
        if s in NON_PAYLOAD:
            continue
        if s.startswith("cam"):
            out[cam], cam = s, cam + 1
        elif s == "gimbal":
            out[mavlink.MAV_COMP_ID_GIMBAL] = s
        else:
            out[user], user = s, user + 1
    return out


@dataclass(frozen=True, kw_only=True)
class RunConfig:
    time_scale: float = 1.0
    control: ControlConfig = field(default_factory=ControlConfig)
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    wait: float = 15.0  # seconds for every vehicle's first heartbeat
    timeouts: ProtocolTimeouts | None = None
    tlog_dir: str | None = None
    max_seconds: float | None = None  # wall seconds before the run aborts everyone
    verify: bool = True  # read every upload back
    repair_policy: RepairPolicy = field(default_factory=RepairPolicy)
    signing_key: SigningKey | None = None  # MAVLink 2 signing on every link (one stream table for all)


class RunError(ElaiaError):
    title = "run"


class Approver(Protocol):
    """Asked before a repair is adopted (`gcs run --approve`: a line on stdin; the console: the a/x keys):
    True adopts it, False rejects it (the halted vehicles keep holding), "abort" rejects it and aborts them."""

    def __call__(self, request: dict[str, Any], /) -> bool | str | Awaitable[bool | str]: ...


class Runner:
    """One mission's execution over its links; `emit` gets every record as a JSON-ready dict."""

    def __init__(
        self,
        mission: Mission,
        fleet: FleetPlan,
        config: RunConfig,
        *,
        emit: Callable[[dict[str, Any]], None],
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
        self._final: Record | None = None  # the controller's finished record, written last (after _leave)
        self._stopping = False
        self._journaling = False  # records go to the journal once this run has begun (or resumed) it
        self.safety = FleetSafety(mission, self.links, subteams=self._subteams)

    # -- clock ----------------------------------------------------------------------------------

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

    # -- the run -------------------------------------------------------------------------------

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
        key = self.config.signing_key
        signing = SigningState(key) if key is not None else None
        status, why, error = "failed", "", None
        async with contextlib.AsyncExitStack() as stack:
            for url in sorted({v.link for v in self.mission.vehicles.values()}):
                if url in self.given_links:
                    self.links[url] = self.given_links[url]
                    continue
                tlog = None
                if self.config.tlog_dir:
                    safe = url.replace("://", "_").replace(":", "_").replace("/", "_")
                    tlog = f"{self.config.tlog_dir.rstrip('/')}/{safe}.tlog"
                self.links[url] = await stack.enter_async_context(
                    open_link(url, timeouts=self.config.timeouts, tlog=tlog, signing=signing)
                )
            self._body = loop.create_task(self._body_run(resume))
            if self.interrupted is not None:
                self._body.cancel()
            try:
                status = await self._body
                why = self._final.data.get("why", "") if self._final is not None else ""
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
            if final is None or final.data.get("status") != status:
                final = Record(
                    kind="finished", time=self.now(), data={"status": status, **({"why": why} if why else {})}
                )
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
                    Record(
                        kind="resumed",
                        time=self.now(),
                        data={
                            "version": ctrl.plan.version,
                            "fired": len(ctrl.progress.fired),
                            "done": sorted(ctrl.progress.done),
                        },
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

    async def _start_gate(self, ctrl: Controller, resume: bool) -> dict[str, str]:
        """The vehicles whose mission on board is not the plan's (upload failed or not verified), with why:
        they are not started (issue 13: a vehicle whose upload was refused flew its old mission). On a
        resume, such a vehicle found armed is made safe at once (it flies a mission the plan does not know)."""
        gated: dict[str, str] = {}
        for v in self.mission.vehicles:
            if self.onboard.get(v) == ctrl.plan.digests[v]:
                continue
            why = self.upload_errors.get(v) or "its mission on board is not the plan's (not verified)"
            gated[v] = f"not started: {why}"
            self._record(Record(kind="not_started", time=self.now(), data={"vehicle": v, "why": why}))
        if len(gated) == len(self.mission.vehicles):
            raise RunError(
                "no vehicle has the plan's mission on board: "
                + "; ".join(f"{v}: {w.removeprefix('not started: ')}" for v, w in gated.items())
            )
        if resume:
            flying = [v for v in gated if self._armed(v)]
            if flying:
                await self._leave("its mission on board is not the plan's", flying)
        return gated

    def _fresh(self) -> Controller:
        conts: Mapping[str, Any] = {}
        if any(e.kind == "identified" for e in self.mission.events):
            team = team_plan(self.fleet.net)
            try:
                conts = repairing.contingencies(self.mission, self.fleet.schedule, team, self.config.planner)
            except ElaiaError as e:
                self.emit(Record(kind="warning", time=0.0, data={"detail": f"no contingencies: {e}"}).to_json())
        branches, missing = branch_plans(self.mission, self.fleet.schedule, self.config.planner)
        for name, why in missing.items():
            self.emit(
                Record(kind="warning", time=0.0, data={"detail": f"predicted event {name}: no branch: {why}"}).to_json()
            )
        ctrl = Controller(self.fleet, config=self.config.control, contingencies=conts, branches=branches)
        if branches:
            self.emit(Record(kind="branches", time=0.0, data={"events": sorted(branches)}).to_json())
        if conts:
            self.emit(Record(kind="contingencies", time=0.0, data={"events": sorted(conts)}).to_json())
        return ctrl

    async def _resume(self) -> tuple[Controller, dict[str, str | None]]:
        if self.journal is None:
            raise RunError("--resume needs a journal")
        info = self.journal.run_info()
        self.epoch = info["epoch"]
        if not info.get("clock", True):
            # the crashed run never set mission time 0 (it died before every vehicle was at its start):
            # its epoch is only when it began, so the clock starts afresh, as for a fresh run
            self.restart_clock = True
            self.epoch = self.clock()
        last = self.journal.last_plan()
        mission = self.mission
        failures = []
        for f in last.failures:
            failure = repairing.Failure(**{k: tuple(v) if k == "road" else v for k, v in f.items()})
            failures.append(failure)
            mission = apply_failure(mission, failure)
        fleet = prepare(mission, last.schedule)
        ctrl = Controller(fleet, config=self.config.control, version=last.version, failures=failures)
        state = self.journal.state()
        current: dict[str, int] = {}
        onboard: dict[str, str | None] = {}
        for v in mission.vehicles:
            link = self.links[mission.vehicles[v].link]
            try:
                items = await link.download(self.sysid[v])
                # the firmware keeps items its own way (ArduPilot: home at 0, packed params): compare as it does
                holds = link.mismatch(self.sysid[v], fleet.items[v], items) is None
                onboard[v] = digest(fleet.items[v]) if holds else None
            except LinkError as e:
                onboard[v] = None
                self.emit(
                    Record(kind="warning", time=self.now(), data={"vehicle": v, "detail": f"download: {e}"}).to_json()
                )
            st = link.registry.get(self.sysid[v])
            current[v] = st.current_seq if st and st.current_seq is not None else state.get("current", {}).get(v, 0)
        ctrl.visited = {v: [tuple(x) for x in xs] for v, xs in state.get("visited", {}).items()}
        ctrl.events = state.get("events", 0)
        self.restored = resume.restore(
            ctrl,
            fired=state.get("fired", {}),
            done=state.get("done", ()),
            current=current,
            lost=state.get("lost", ()),
            halted=state.get("halted", ()),
            held=state.get("held", ()),
            aborted=state.get("aborted", ()),
            pending=state.get("pending"),
            now=self.now(),
        )
        self.fleet = fleet
        return ctrl, onboard

    async def _wait_all(self) -> None:
        async def one(n: str) -> None:
            link = self.links[self.mission.vehicles[n].link]
            state = await link.wait_vehicle(self.sysid[n], timeout=self.config.wait)
            wrong = stated_mismatch(self.mission.vehicles[n].firmware, state.autopilot)
            if wrong is not None:
                raise RunError(f"firmware: {wrong}")
            # MISSION_CURRENT tells where a resumed vehicle is; wait for one briefly
            await link.wait_until(lambda: link.registry.get(self.sysid[n]).current_seq is not None, 2.0)

        results = await asyncio.gather(*(one(n) for n in self.mission.vehicles), return_exceptions=True)
        missing = [
            f"{n} ({r})" for n, r in zip(self.mission.vehicles, results, strict=True) if isinstance(r, BaseException)
        ]
        if missing:
            raise RunError("vehicles not found: " + "; ".join(missing))

    async def _upload_fences(self) -> None:
        """Each vehicle's geofence and rally points (mission types 1, 2), verified, after its mission: a vehicle
        whose fence is not on board is not started (the start gate sees it as not holding the plan)."""

        async def one(v: str) -> None:
            link, sysid = self.links[self.mission.vehicles[v].link], self.sysid[v]
            for what, items in (("fence", self.fleet.fence.get(v, ())), ("rally", self.fleet.rally.get(v, ()))):
                if not items or v not in self.onboard:
                    continue
                error = None
                try:
                    await link.upload(sysid, items, mission_type=items[0].mission_type)
                    await link.verify(sysid, items)
                except LinkError as e:
                    error = f"{what} upload failed: {e.title}: {e}"
                    self.onboard.pop(v, None)
                    self.upload_errors[v] = error
                self._record(
                    Record(
                        kind="fence_upload",
                        time=self.now(),
                        data={"vehicle": v, "what": what, "items": len(items), "ok": error is None, "error": error},
                    )
                )

        await asyncio.gather(*(one(v) for v in self.mission.vehicles))

    async def _drain_uploads(self) -> None:
        await asyncio.gather(*(q.join() for q in self.queues.values()))

    async def _start_vehicles(self, resume: bool, skip: set[str] | None = None) -> None:
        """Start every vehicle its firmware's way (mode, arming, mission start), but those in `skip`; if any
        cannot start, the others stop starting and `run` makes the armed ones safe (RunError)."""
        failed: list[str] = []

        async def one(n: str) -> None:
            if n in (skip or ()):
                return
            link = self.links[self.mission.vehicles[n].link]
            sysid = self.sysid[n]
            st = link.registry.get(sysid)
            if resume and st is not None:
                first = min(self.controller.plan.holds.get(n, {}).values(), default=0)
                # armed: it is flying its mission or holding in its reaction; disarmed past its start: done
                if st.armed or (st.current_seq or 0) > first:
                    return
            for step in link.firmware(sysid).start_steps(self.mission.vehicles[n].kind):
                if failed:  # another vehicle could not start: no more take-offs
                    raise RunError(f"not started: {', '.join(failed)} could not start")
                try:
                    if step.action == "mode":
                        await link.set_mode(sysid, step.mode)
                    elif step.action == "arm":
                        self.arm_sent.add(n)
                        try:
                            await link.arm(sysid)
                        except CommandRejected:
                            self.arm_sent.discard(n)  # it said no: it is not armed (a time-out leaves it unknown)
                            raise
                    else:
                        await link.start_mission(sysid)
                except LinkError as e:
                    failed.append(n)
                    raise RunError(f"{step}: {e}") from e
            self._dispatch([Record(kind="started", time=self.now(), data={"vehicle": n})])

        results = await asyncio.gather(*(one(n) for n in self.mission.vehicles), return_exceptions=True)
        for r in results:
            if isinstance(r, asyncio.CancelledError):
                raise r
        bad = [f"{n}: {r}" for n, r in zip(self.mission.vehicles, results, strict=True) if isinstance(r, BaseException)]
        if bad:
            raise RunError("could not start " + "; ".join(bad))

    def _subteams(self) -> Mapping[str, Any]:
        ctrl = self.controller
        if ctrl is None:
            return {}
        try:
            return ctrl.plan.team.subteams
        except ElaiaError:
            return {}

    async def _leave(self, why: str, names: list[str] | None = None) -> SafetyReport | None:
        """Make every armed vehicle safe as the GCS stops commanding it (a flying copter RTLs, a copter on the
        ground is disarmed, a rover holds and is disarmed): no vehicle is left armed without a mission running.
        Reported as a `safety` record; bounded by LEAVE_S."""
        if names is None:
            names = [n for n in self.mission.vehicles if self._armed(n) or n in self.arm_sent]
        if not names:
            return None
        try:
            report = await asyncio.wait_for(self.safety.leave(names, why, maybe_armed=self.arm_sent), LEAVE_S)
        except TimeoutError:
            self._record(
                Record(
                    kind="warning",
                    time=self.now(),
                    data={"detail": f"making the fleet safe took over {LEAVE_S:g} s; given up", "vehicles": names},
                )
            )
            return None
        self._record(Record(kind="safety", time=self.now(), data=report.to_json()))
        return report

    async def safety_command(
        self, command: SafetyCommand, who: str | list[str] | None = None, *, force: bool = False, why: str = "operator"
    ) -> SafetyReport:
        """Hold / RTL / land / disarm (gcs.safety) for a vehicle, a subteam or all, in any state of the run:
        while the mission runs the plan stops counting on those vehicles first (a hold can be resumed, the
        others take them out of the mission); KeyError for an unknown name."""
        names = self.safety.names(who)
        ctrl = self.controller
        decisions = self.safety.decisions(command, names, force=force)
        running = ctrl is not None and self.live and ctrl.phase not in ("done", "aborted")
        if running:
            modes = {d.vehicle: s.mode for d in decisions for s in d.steps if s.action == "mode"}
            acted = [d.vehicle for d in decisions if d.steps]
            if acted:
                self._dispatch(ctrl.operator_safety(acted, command, modes, self.now()))
        report = await self.safety.carry_out(command, decisions, why=why)
        self._record(Record(kind="safety", time=self.now(), data=report.to_json()))
        if running:
            self._dispatch(ctrl.finish_if_all_out(f"operator {command}", self.now()))
        return report

    def _armed(self, n: str) -> bool:
        st = self.links[self.mission.vehicles[n].link].registry.get(self.sysid[n])
        return st is not None and st.armed

    async def _disarm(self, names: list[str], why: str) -> None:
        """Disarm vehicles (a copter in the air is landed first), reporting each as a record."""

        def flies(n: str) -> bool:
            return kind_of(self.mission.vehicles[n].kind).flies

        async def one(n: str) -> None:
            link = self.links[self.mission.vehicles[n].link]
            sysid = self.sysid[n]
            try:
                st = link.registry.get(sysid)
                if flies(n) and st is not None and st.position is not None and st.position.relative_alt > 1.0:
                    await link.set_mode(sysid, "LAND")
                    return
                await link.disarm(sysid)
                self._record(Record(kind="disarmed", time=self.now(), data={"vehicle": n, "why": why}))
            except LinkError as e:
                self._record(
                    Record(
                        kind="warning",
                        time=self.now(),
                        data={
                            "vehicle": n,
                            "detail": f"could not disarm after {why}: {e.title}: {e}",
                        },
                    )
                )

        await asyncio.gather(*(one(n) for n in names))

    def _heard_before_live(self) -> None:
        """Each vehicle's last heartbeat before observations reached the controller: the monitor times
        out from it (wall seconds), so a vehicle silent since before the start is lost all the same."""
        for n, v in self.mission.vehicles.items():
            st = self.links[v.link].registry.get(self.sysid[n])
            if st is not None:
                self._feed(Heartbeat(vehicle=n, wall=st.last_heartbeat, mode=st.mode, armed=st.armed))

    async def _ready_at_start(self, ctrl: Controller, timeout: float = 60.0, skip: set[str] | None = None) -> None:
        """Wait until every vehicle (but those in `skip`, not started) holds at its first synchronisation (a
        copter has taken off): the plan's time 0 is the departure, so take-off time does not count against
        its windows."""

        async def at_start(v: str) -> bool:
            first = min(ctrl.plan.holds.get(v, {}).values(), default=None)
            link = self.links[self.mission.vehicles[v].link]

            def there() -> bool:
                st = link.registry.get(self.sysid[v])
                return first is None or (st is not None and st.current_seq == first)

            return await link.wait_until(there, timeout)

        if all(await asyncio.gather(*(at_start(v) for v in self.mission.vehicles if v not in (skip or ())))):
            return
        self._dispatch(
            [
                Record(
                    kind="warning",
                    time=self.now(),
                    data={"detail": f"not all vehicles at their start after {timeout:g} s; starting the clock anyway"},
                )
            ]
        )

    # -- observations in ------------------------------------------------------------------------

    async def _listen(self, url: str, link: Link) -> None:
        async for item in link.events():
            if not isinstance(item, Received):
                continue
            name = self.name_of.get((url, item.sysid))
            if name is None:
                continue
            for obs in self._observations(name, link, item):
                self._feed(obs)

    def _observations(self, v: str, link: Link, r: Received) -> list:
        msg, kind = r.msg, r.msg.get_type()
        state = link.registry.get(r.sysid)
        if state is None:
            return []
        if kind == "HEARTBEAT":
            if r.compid == state.compid:
                # the mode's role (PX4's AUTO.MISSION is AUTO): the controller speaks of what a mode does
                return [Heartbeat(vehicle=v, wall=r.time, mode=state.role, armed=state.armed)]
            service = self.payloads[v].get(r.compid)
            if service is None:
                return []
            return [ComponentStatus(vehicle=v, service=service, ok=msg.system_status not in BAD_STATES, wall=r.time)]
        if r.compid != state.compid:
            return []
        if kind == "MISSION_CURRENT":
            done = getattr(msg, "mission_state", 0) == mavlink.MISSION_STATE_COMPLETE
            return [MissionCurrent(vehicle=v, seq=msg.seq, complete=done)]
        if kind == "MISSION_ITEM_REACHED":
            return [ItemReached(vehicle=v, seq=msg.seq)]
        if kind == "STATUSTEXT":
            text = msg.text if isinstance(msg.text, str) else bytes(msg.text).decode("utf-8", "replace")
            text = text.rstrip("\x00")
            # a vehicle (or its payload's software) reports a predicted event's outcome as "outcome: NAME"
            m = OUTCOME.match(text)
            if m:
                return [StatusText(vehicle=v, text=text), Outcome(event=m.group(1))]
            return [StatusText(vehicle=v, text=text)]
        if kind == "SYS_STATUS":
            out: list = [SensorsHealth(vehicle=v, healthy=bool(state.sensors_healthy))]
            if msg.battery_remaining >= 0:
                out.append(BatteryLevel(vehicle=v, remaining=float(msg.battery_remaining)))
            return out
        if kind == "GLOBAL_POSITION_INT":
            e, n = to_local(self.mission.origin.lat, self.mission.origin.lon, msg.lat / 1e7, msg.lon / 1e7)
            return [PositionFix(vehicle=v, east=e, north=n)]
        return []

    def _feed(self, obs) -> None:
        if self.controller is None or not (self.live or isinstance(obs, ActionFailed)):
            return
        self._dispatch(self.controller.observe(obs, self.now(), wall=self.wall()))

    async def _ticker(self) -> None:
        while True:
            await asyncio.sleep(TICK_S)
            ctrl = self.controller
            self._dispatch(ctrl.tick(self.now(), self.wall()))
            limit = self.config.max_seconds
            if limit is not None and self.wall() - self.started_wall > limit and ctrl.phase not in ("done", "aborted"):
                self._dispatch([Record(kind="time_limit", time=self.now(), data={"seconds": limit})])
                self._dispatch(ctrl.abort(None, self.now()))

    # -- actions out ------------------------------------------------------------------------------

    def _dispatch(self, actions: list[Action]) -> None:
        # journal first, then say it: a crash never loses what stdout showed
        # the controller's finished record is written last, once `run` has made the fleet safe
        for a in actions:
            if isinstance(a, Record) and a.kind == "finished" and self._final is None:
                self._final = a
        actions = [a for a in actions if not (isinstance(a, Record) and a.kind == "finished")]
        records = [a for a in actions if isinstance(a, Record)]
        for r in records:
            self._journal_record(r)
        if any(
            r.kind in ("firing", "plan", "event", "repair_request", "approval_needed", "operator", "abort")
            for r in records
        ):
            self._save_state()
        for r in records:
            self.emit(r.to_json())
        for a in actions:
            if isinstance(a, Record):
                continue
            if isinstance(a, Finished):
                if self.finished is not None and not self.finished.done():
                    self.finished.set_result(a.status)
            elif isinstance(a, RequestRepair):
                if not self._stopping:
                    self.tasks.append(asyncio.get_running_loop().create_task(self._repair(a)))
            else:
                self.queues[a.vehicle].put_nowait(a)

    def _record(self, r: Record) -> None:
        self._journal_record(r)
        self.emit(r.to_json())

    def _journal_record(self, r: Record) -> None:
        if self.journal is None or not self._journaling:
            return
        if r.kind == "firing":
            self.journal.firing(r.data["version"], r.data["transition"], r.time)
        elif r.kind == "plan" and self.controller is not None:
            self._journal_plan(self.controller, r.time, r.data.get("why", ""))
        self.journal.event(r.time, r.kind, r.data)

    def _journal_plan(self, ctrl: Controller, time_: float = 0.0, why: str = "initial plan") -> None:
        if self.journal is None:
            return
        self.journal.plan(
            ctrl.plan.version,
            time_,
            why,
            ctrl.plan.fleet.schedule,
            [{k: v for k, v in asdict(f).items() if v is not None} for f in ctrl.failures],
            dict(ctrl.plan.digests),
        )
        self._save_state()

    def _save_state(self) -> None:
        if self.journal is not None and self.controller is not None:
            self.journal.save_state(resume.saved_state(self.controller))

    async def _worker(self, v: str) -> None:
        q = self.queues[v]
        while True:
            action = await q.get()
            try:
                await self._execute(action)
            except LinkError as e:
                self._feed(ActionFailed(vehicle=v, action=type(action).__name__, error=f"{e.title}: {e}"))
                if isinstance(action, Upload) and self.live:
                    await self._upload_lost(v, action, e)
            finally:
                q.task_done()

    async def _upload_lost(self, v: str, a: Upload, e: LinkError) -> None:
        """A mid-mission upload failed: what the vehicle holds is not the plan's, so the release and the AUTO
        queued after the upload must not go out; the vehicle leaves the plan (an event: the repair plans
        without it) and is made safe."""
        q = self.queues[v]
        while not q.empty():
            q.get_nowait()
            q.task_done()
        self._dispatch(self.controller.out_of_plan(v, f"version {a.version} not on board ({e.title}: {e})", self.now()))
        await self._leave(f"{v}: its mission on board is not the plan's", [v])

    async def _execute(self, a: Action) -> None:
        v = a.vehicle
        link = self.links[self.mission.vehicles[v].link]
        sysid = self.sysid[v]
        if v in self.controller.progress.lost and not isinstance(a, SetMode):
            return
        if isinstance(a, SetCurrent):
            await self._set_current(link, sysid, a.seq)
            self._feed(CurrentSet(vehicle=v, seq=a.seq))
        elif isinstance(a, SetMode):
            self._feed(ModeCommanded(vehicle=v, mode=a.mode))  # before: its heartbeat may beat set_mode's return
            await link.set_mode(sysid, a.mode)
        elif isinstance(a, PauseVehicle):
            await (link.resume(sysid) if a.resume else link.pause(sysid))
        elif isinstance(a, Upload):
            started = time.perf_counter()
            ok, error = True, None
            progress = None
            if self.upload_progress is not None:

                def progress(ev, v=v, report=self.upload_progress):
                    report(v, ev.done, ev.total)

            try:
                if a.partial and link.firmware(sysid).partial_writes:
                    await link.write_partial(sysid, a.items, progress=progress)
                elif a.partial:  # PX4 takes no partial writes: the version's whole mission goes up
                    await link.upload(sysid, self.controller.plan.items[v], progress=progress)
                else:
                    await link.upload(sysid, a.items, progress=progress)
                if self.config.verify:
                    await link.verify(
                        sysid, self.controller.plan.items[v] if a.version == self.controller.plan.version else a.items
                    )
            except LinkError as e:
                ok, error = False, f"{e.title}: {e}"
                self.onboard.pop(v, None)  # what the vehicle holds now is not known to be any plan's
                self.upload_errors[v] = f"upload failed: {error}"
                raise
            else:
                if a.version == self.controller.plan.version:
                    # verified when --no-verify is not given; else the vehicle's MISSION_ACK ACCEPTED
                    self.onboard[v] = a.digest
                    self.upload_errors.pop(v, None)
            finally:
                self._record(
                    Record(
                        kind="upload",
                        time=self.now(),
                        data={
                            "vehicle": v,
                            "version": a.version,
                            "partial": a.partial,
                            "items": len(a.items),
                            "first": a.items[0].seq if a.items else None,
                            "ok": ok,
                            "error": error,
                            "seconds": round(time.perf_counter() - started, 3),
                        },
                    )
                )
                if self.journal:
                    self.journal.upload(
                        time=self.now(),
                        version=a.version,
                        vehicle=v,
                        partial=a.partial,
                        items=len(a.items),
                        digest=a.digest,
                        ok=ok,
                        error=error,
                    )

    async def _set_current(self, link: Link, sysid: int, seq: int) -> None:
        """Make `seq` current, acknowledged (see `Link.jump`)."""
        await link.jump(sysid, seq)

    async def _solve_repair(self, ctrl: Controller, failure, state) -> repairing.RepairResult:
        scratch = ctrl.pending is not None and ctrl.pending.scratch
        mission, schedule = ctrl.mission, ctrl.plan.fleet.schedule
        if scratch:
            return await asyncio.to_thread(
                repairing.replan_from_scratch, mission, schedule, failure, state, self.config.planner
            )
        return await asyncio.to_thread(
            repairing.repair,
            mission,
            schedule,
            ctrl.plan.team,
            failure,
            state,
            self.config.planner,
            policy=self.config.repair_policy,
        )

    async def _repair(self, req: RequestRepair) -> None:
        ctrl = self.controller
        try:
            result = await self._solve_repair(ctrl, req.failure, req.state)
        except ElaiaError as e:
            self._dispatch(ctrl.repair_failed(req.event, f"{e.title}: {e}", self.now()))
            return
        self._dispatch(ctrl.repaired(req.event, result, self.now()))
        if ctrl.phase == "approval":
            proposed = self.now()
            answer = await self._ask_approval(req.event)
            ok = answer is True
            if ok and ctrl.phase == "approval" and self.now() - proposed > STALE_APPROVAL_S:
                await self._resolve_approved(ctrl, req, proposed)
            # a rejection keeps the halted vehicles holding for the operator to decide; "abort" (nobody is
            # left to ask) aborts them
            self._dispatch(ctrl.approve(self.now()) if ok else ctrl.reject(self.now(), abort=answer == "abort"))

    async def _resolve_approved(self, ctrl: Controller, req: RequestRepair, proposed: float) -> None:
        """The operator took a while: the vehicles that were not halted have moved on, so solve the approved
        repair again from where the execution is now (the earlier result stands if this one fails)."""
        waited = self.now() - proposed
        state = ctrl.execution_state(self.now())
        try:
            result = await self._solve_repair(ctrl, req.failure, state)
        except ElaiaError as e:
            self._record(
                Record(
                    kind="warning",
                    time=self.now(),
                    data={
                        "detail": f"repair {req.event} not re-solved after the approval ({e.title}: {e}); adopting it as proposed"
                    },
                )
            )
            return
        if ctrl.phase != "approval" or ctrl.pending is None or ctrl.pending.event != req.event:
            return
        self._record(
            Record(kind="repair_resolved", time=self.now(), data={"id": req.event, "waited": round(waited, 1)})
        )
        self._dispatch(ctrl.repaired(req.event, result, self.now()))

    async def _ask_approval(self, event: int) -> bool | str:
        """True to adopt the repair, False to reject it (the halted vehicles keep holding), "abort" to reject
        it and abort them."""
        if self.approve_fn is None:
            return "abort"  # approval asked for, and nobody to ask: the halted vehicles are not left holding
        answer = self.approve_fn({"event": event})
        if inspect.isawaitable(answer):
            answer = await answer
        return answer if answer == "abort" else bool(answer)

    # -- operator (the console calls these) --------------------------------------------------------

    def pause(self, who: str | list[str] | None = None) -> None:
        self._dispatch(self.controller.pause(who, self.now()))

    def resume(self, who: str | list[str] | None = None) -> None:
        self._dispatch(self.controller.resume(who, self.now()))

    def conflicts(self) -> list[tuple[str, str]]:
        """(vehicle, what) for every vehicle another address claims: its frames are ignored until accepted."""
        by_sysid = {(v.link, v.sysid): name for name, v in self.mission.vehicles.items()}
        return [
            (by_sysid.get((url, c.sysid), f"sysid {c.sysid}"), c.describe())
            for url, link in self.links.items()
            for c in link.conflicts()
            if (url, c.sysid) in by_sysid
        ]

    def accept_peer(self, name: str) -> str:
        """The operator's word that vehicle `name` really is at the address now claiming its sysid (a
        reboot on a new UDP port); KeyError for an unknown vehicle, LinkError when no other address claims it."""
        if name not in self.mission.vehicles:
            raise KeyError(f"no vehicle {name!r}; the fleet is {', '.join(self.mission.vehicles)}")
        v = self.mission.vehicles[name]
        link = self.links.get(v.link)
        if link is None:
            raise KeyError(f"{name}'s link is not open")
        moved = link.accept_peer(v.sysid)
        data = {"vehicle": name, "sysid": v.sysid, "detail": "accepted by the operator"}
        if moved is not None:
            data |= {"old": str(moved.old), "new": str(moved.new)}
        self.emit(Record(kind="peer_accepted", time=self.now(), data=data).to_json())
        return f"{name} (sysid {v.sysid}) is now heard at {data.get('new', 'the address claiming it')}"

    def outcome(self, event: str) -> None:
        """The operator reports a predicted event's outcome."""
        self._dispatch(self.controller.observe(Outcome(event=event), self.now()))

    def abort(self, who: str | list[str] | None = None, how: str | None = None) -> None:
        self._dispatch(self.controller.abort(who, self.now(), how))

    async def replan(self, why: str = "operator replan") -> bool:
        """Re-plan every unfinished task with every vehicle from where the execution is, and adopt it
        (uploading to the vehicles whose items change). False when a repair is under way instead."""
        ctrl = self.controller
        if ctrl is None or ctrl.phase != "executing":
            return False
        state = ctrl.execution_state(self.now())
        # missions.repair re-plans the rest of a mission after a failure; the operator's replan is one
        # that hits nothing: a task that is done (or, early on, one not yet running) being "late"
        quiet = sorted(state.done) or sorted(set(ctrl.mission.tasks) - state.running)
        if not quiet:
            return False
        failure = repairing.Failure(kind="late", task=quiet[0])
        self._record(Record(kind="replan_request", time=self.now(), data={"why": why}))
        try:
            result = await asyncio.to_thread(
                repairing.replan_from_scratch,
                ctrl.mission,
                ctrl.plan.fleet.schedule,
                failure,
                state,
                self.config.planner,
            )
        except ElaiaError as e:
            self._record(Record(kind="replan_failed", time=self.now(), data={"why": why, "error": f"{e.title}: {e}"}))
            return True
        if ctrl.phase != "executing":  # an event arrived while solving: its repair wins
            self._record(
                Record(
                    kind="replan_failed",
                    time=self.now(),
                    data={"why": why, "error": "an event arrived while re-planning; its repair goes first"},
                )
            )
            return True
        # the controller's adjustment step (dispatch, upload only what changed), as after a repair
        self._dispatch(
            ctrl.adopt(result.schedule, result.mission, result.changed_vehicles, self.now(), why=why, event=None)
        )
        return True
