"""The runner's start sequence: every vehicle heard, the controller made (fresh or resumed from the journal),
fences uploaded, the start gate, each vehicle started its firmware's way, the clock started at the departure."""

from __future__ import annotations

import asyncio
from collections.abc import Callable, Mapping, Sequence
from functools import partial
from typing import Any

from gcs.execution import preflight, repairing, resume
from gcs.execution.acting import VehicleActions
from gcs.execution.active import digest
from gcs.execution.clock import RunClock
from gcs.execution.controller import Controller
from gcs.execution.fleetlinks import FleetLinks
from gcs.execution.journal import Journal
from gcs.execution.leave import Safekeeping
from gcs.execution.records import Branches, Contingencies, Failsafes, FenceUploaded, NotStarted, Started, Warned
from gcs.execution.repairing import apply_failure
from gcs.execution.runconfig import RunConfig, RunError
from gcs.execution.signals import Action, Heartbeat, Observation, Record
from gcs.fleetplan import FleetPlan, prepare
from gcs.preflight import failsafes
from missions.branches import branch_plans
from missions.errors import ElaiaError
from missions.net.hierarchy import team_plan
from vehicles.firmware import stated_mismatch
from vehicles.link import CommandRejected, LinkError

READY_S = 120.0  # wall seconds every vehicle gets to have a position estimate before any is started


class StartSequence:
    """How a run begins. It owns the fleet plan it starts from (a resume's is the journal's), what a resume
    restores and whether its clock starts afresh; its ports: the fleet's links, the vehicle actions (what is
    on board), the safekeeping (vehicles asked to arm, made safe), `record`, `emit` (said, not journaled),
    `dispatch`, `feed`, the journal to resume from and the clock."""

    def __init__(
        self,
        fleet_plan: FleetPlan,
        config: RunConfig,
        fleet: FleetLinks,
        *,
        actions: VehicleActions,
        keeper: Safekeeping,
        record: Callable[[Record], None],
        emit: Callable[[Record], None],
        dispatch: Callable[[Sequence[Action]], None],
        feed: Callable[[Observation], None],
        journal: Journal | None,
        clock: RunClock,
    ) -> None:
        self.fleet, self.config, self.links, self.mission = fleet_plan, config, fleet, fleet.mission
        self.actions, self.keeper = actions, keeper
        self.record, self.emit, self.dispatch, self.feed = record, emit, dispatch, feed
        self.journal, self.clock = journal, clock
        self.sysid = fleet.sysid
        self.restored: list[Action] = []
        self.restart_clock = False  # a resume whose crashed run had not started the mission clock

    async def gate(self, ctrl: Controller, resume: bool) -> dict[str, str]:
        """The vehicles whose mission on board is not the plan's (upload failed or not verified), with why:
        they are not started (issue 13: a vehicle whose upload was refused flew its old mission). On a
        resume, such a vehicle found armed is made safe at once (it flies a mission the plan does not know)."""
        gated: dict[str, str] = {}
        for v in self.mission.vehicles:
            if self.actions.onboard.get(v) == ctrl.plan.digests[v]:
                continue
            why = self.actions.upload_errors.get(v) or "its mission on board is not the plan's (not verified)"
            gated[v] = f"not started: {why}"
            self.record(NotStarted(time=self.clock.now(), vehicle=v, why=why))
        if len(gated) == len(self.mission.vehicles):
            raise RunError(
                "no vehicle has the plan's mission on board: "
                + "; ".join(f"{v}: {w.removeprefix('not started: ')}" for v, w in gated.items())
            )
        if resume:
            flying = [v for v in gated if self.links.armed(v)]
            if flying:
                await self.keeper.leave("its mission on board is not the plan's", flying)
        return gated

    async def fresh(self) -> Controller:
        """The controller of a fresh run, with the contingencies and branches solved beforehand (in a thread:
        CP-SAT releases the GIL, the links' loop goes on; the solver's seed and workers keep them the same)."""
        conts: Mapping[str, Any] = {}
        if any(e.kind == "identified" for e in self.mission.events):
            team = team_plan(self.fleet.net)
            try:
                conts = await asyncio.to_thread(
                    repairing.contingencies, self.mission, self.fleet.schedule, team, self.config.planner
                )
            except ElaiaError as e:
                self.emit(Warned(time=0.0, detail=f"no contingencies: {e}"))
        branches, missing = await asyncio.to_thread(
            branch_plans, self.mission, self.fleet.schedule, self.config.planner
        )
        for name, why in missing.items():
            self.emit(Warned(time=0.0, detail=f"predicted event {name}: no branch: {why}"))
        ctrl = Controller(self.fleet, config=self.config.control, contingencies=conts, branches=branches)
        if branches:
            self.emit(Branches(time=0.0, events=sorted(branches)))
        if conts:
            self.emit(Contingencies(time=0.0, events=sorted(conts)))
        return ctrl

    async def resume(self) -> tuple[Controller, dict[str, str | None]]:
        if self.journal is None:
            raise RunError("--resume needs a journal")
        info = self.journal.run_info()
        self.clock.restore(info["epoch"])
        if not info.get("clock", True):
            # the crashed run never set mission time 0 (it died before every vehicle was at its start):
            # its epoch is only when it began, so the clock starts afresh, as for a fresh run
            self.restart_clock = True
            self.clock.start()
        last = self.journal.last_plan()
        mission = self.mission
        failures = []
        for f in last.failures:
            failure = repairing.failure_from_json(f)
            failures.append(failure)
            mission = apply_failure(mission, failure)
        fleet = prepare(mission, last.schedule)
        ctrl = Controller(fleet, config=self.config.control, version=last.version, failures=failures)
        state = self.journal.state()
        current: dict[str, int] = {}
        onboard: dict[str, str | None] = {}
        for v in mission.vehicles:
            link = self.links.link(v)
            try:
                items = await link.mission.download(self.sysid[v])
                # the firmware keeps items its own way (ArduPilot: home at 0, packed params): compare as it does
                holds = link.mission.mismatch(self.sysid[v], fleet.items[v], items) is None
                onboard[v] = digest(fleet.items[v]) if holds else None
            except LinkError as e:
                onboard[v] = None
                self.emit(Warned(time=self.clock.now(), vehicle=v, detail=f"download: {e}"))
            st = link.registry.get(self.sysid[v])
            current[v] = st.current_seq if st and st.current_seq is not None else state.get("current", {}).get(v, 0)
        ctrl.visited = {v: [tuple(x) for x in xs] for v, xs in state.get("visited", {}).items()}
        ctrl.reactions.events = state.get("events", 0)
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
            now=self.clock.now(),
        )
        self.fleet = fleet
        return ctrl, onboard

    async def wait_all(self) -> None:
        async def one(n: str) -> None:
            link = self.links.link(n)
            state = await link.vehicles.wait(self.sysid[n], timeout=self.config.wait)
            wrong = stated_mismatch(self.mission.vehicles[n].firmware, state.autopilot)
            if wrong is not None:
                raise RunError(f"firmware: {wrong}")
            # MISSION_CURRENT tells where a resumed vehicle is; wait for one briefly
            await link.vehicles.wait_until(lambda: link.registry.known(self.sysid[n]).current_seq is not None, 2.0)

        results = await asyncio.gather(*(one(n) for n in self.mission.vehicles), return_exceptions=True)
        missing = [
            f"{n} ({r})" for n, r in zip(self.mission.vehicles, results, strict=True) if isinstance(r, BaseException)
        ]
        if missing:
            raise RunError("vehicles not found: " + "; ".join(missing))

    async def upload_fences(self) -> None:
        """Each vehicle's geofence and rally points (mission types 1, 2), verified, after its mission: a vehicle
        whose fence is not on board is not started (the start gate sees it as not holding the plan)."""

        onboard, upload_errors = self.actions.onboard, self.actions.upload_errors

        async def one(v: str) -> None:
            link, sysid = self.links.link(v), self.links.sysid[v]
            for what, items in (("fence", self.fleet.fence.get(v, ())), ("rally", self.fleet.rally.get(v, ()))):
                if not items or v not in onboard:
                    continue
                error = None
                try:
                    await link.mission.upload(sysid, items, mission_type=items[0].mission_type)
                    await link.mission.verify(sysid, items)
                except LinkError as e:
                    error = f"{what} upload failed: {e.title}: {e}"
                    onboard.pop(v, None)
                    upload_errors[v] = error
                self.record(
                    FenceUploaded(
                        time=self.clock.now(), vehicle=v, what=what, items=len(items), ok=error is None, error=error
                    )
                )

        await asyncio.gather(*(one(v) for v in self.mission.vehicles))

    async def check_failsafes(self) -> None:
        """The pre-flight check, with the fences: one record per vehicle saying what it will do if this GCS is
        lost (a warning when nothing, or when its parameters could not be read)."""

        async def one(v: str) -> None:
            r = await failsafes(self.links.link(v), self.links.sysid[v], v, self.mission.vehicles[v].kind)
            self.record(Failsafes(time=self.clock.now(), vehicle=v, line=r.line, warning=r.warning, params=r.params))

        await asyncio.gather(*(one(v) for v in self.mission.vehicles))

    async def check_cameras(self, ctrl: Controller) -> None:
        """Pre-flight: a warning for each vehicle that may take none of the pictures its tasks need."""
        self.dispatch(await preflight.cameras(self.links, ctrl.plan.photos, self.clock.now))

    async def ready_to_start(self, skip: set[str] | None = None, timeout: float = READY_S) -> None:
        """Hold every vehicle on the ground until all have a position estimate (a 3D GPS fix and a position
        that is not ArduPilot's 0, 0): a PX4 quad takes off as it arms, and would hover at its first hold
        while an ArduPilot vehicle waits for its estimate. RunError (nothing armed) if one has none in time."""

        def ready(v: str) -> bool:
            st = self.links.state(v)
            if st is None:
                return False
            return st.gps is not None and st.gps.fix_type >= 3 and st.position is not None and st.position.fixed

        names = [v for v in self.mission.vehicles if v not in (skip or ())]
        results = await asyncio.gather(
            *(self.links.link(v).vehicles.wait_until(partial(ready, v), timeout) for v in names)
        )
        late = [v for v, ok in zip(names, results, strict=True) if not ok]
        if late:
            raise RunError(f"no position estimate after {timeout:g} s: {', '.join(late)}; no vehicle started")

    async def start_vehicles(self, ctrl: Controller, resume: bool, skip: set[str] | None = None) -> None:
        """Start every vehicle its firmware's way (mode, arming, mission start), but those in `skip`; if any
        cannot start, the others stop starting and `run` makes the armed ones safe (RunError)."""
        failed: list[str] = []

        async def one(n: str) -> None:
            if n in (skip or ()):
                return
            link = self.links.link(n)
            sysid = self.links.sysid[n]
            st = link.registry.get(sysid)
            if resume and st is not None:
                first = min(ctrl.plan.holds.get(n, {}).values(), default=0)
                # armed: it is flying its mission or holding in its reaction; disarmed past its start: done
                if st.armed or (st.current_seq or 0) > first:
                    return
            for step in link.vehicles.firmware(sysid).start_steps(self.mission.vehicles[n].kind):
                if failed:  # another vehicle could not start: no more take-offs
                    raise RunError(f"not started: {', '.join(failed)} could not start")
                try:
                    if step.action == "mode":
                        assert step.mode is not None  # a mode step names its mode
                        await link.command.set_mode(sysid, step.mode)
                    elif step.action == "arm":
                        self.keeper.arm_sent.add(n)
                        try:
                            await link.command.arm(sysid)
                        except CommandRejected:
                            self.keeper.arm_sent.discard(
                                n
                            )  # it said no: it is not armed (a time-out leaves it unknown)
                            raise
                    else:
                        await link.mission.start(sysid)
                except LinkError as e:
                    failed.append(n)
                    raise RunError(f"{step}: {e}") from e
            self.dispatch([Started(time=self.clock.now(), vehicle=n)])

        results = await asyncio.gather(*(one(n) for n in self.mission.vehicles), return_exceptions=True)
        for r in results:
            if isinstance(r, asyncio.CancelledError):
                raise r
        bad = [f"{n}: {r}" for n, r in zip(self.mission.vehicles, results, strict=True) if isinstance(r, BaseException)]
        if bad:
            raise RunError("could not start " + "; ".join(bad))

    async def ready_at_start(self, ctrl: Controller, timeout: float = 60.0, skip: set[str] | None = None) -> None:
        """Wait until every vehicle (but those in `skip`, not started) holds at its first synchronisation (a
        copter has taken off): the plan's time 0 is the departure, so take-off time does not count against
        its windows."""

        async def at_start(v: str) -> bool:
            first = min(ctrl.plan.holds.get(v, {}).values(), default=None)
            link = self.links.link(v)

            def there() -> bool:
                st = link.registry.get(self.sysid[v])
                return first is None or (st is not None and st.current_seq == first)

            return await link.vehicles.wait_until(there, timeout)

        if all(await asyncio.gather(*(at_start(v) for v in self.mission.vehicles if v not in (skip or ())))):
            return
        self.dispatch(
            [
                Warned(
                    time=self.clock.now(),
                    detail=f"not all vehicles at their start after {timeout:g} s; starting the clock anyway",
                )
            ]
        )

    def heard_before_live(self) -> None:
        """Each vehicle's last heartbeat before observations reached the controller: the monitor times
        out from it (wall seconds), so a vehicle silent since before the start is lost all the same."""
        for n in self.mission.vehicles:
            st = self.links.state(n)
            if st is not None:
                self.feed(Heartbeat(vehicle=n, wall=st.last_heartbeat, mode=st.mode, armed=st.armed))
