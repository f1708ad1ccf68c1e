"""Actions out: records to the recorder, vehicle actions to one worker queue per vehicle, repair requests
to the repair loop; and the vehicle actions carried out over the links."""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections.abc import Awaitable, Callable, Coroutine, Sequence
from typing import Any

from gcs.execution.claims import ClaimHold
from gcs.execution.controller import Controller
from gcs.execution.fleetlinks import FleetLinks
from gcs.execution.recorder import Recorder
from gcs.execution.records import Uploaded
from gcs.execution.signals import (
    Action,
    ActionFailed,
    CurrentSet,
    Finished,
    ModeCommanded,
    Observation,
    PauseVehicle,
    RequestRepair,
    SetCurrent,
    SetMode,
    Upload,
    VehicleAction,
)
from vehicles.link import LinkError


class Dispatcher:
    """Where the controller's actions go (the run's dispatch port). It owns the vehicles' queues, the run's
    tasks and the future `run()` waits on; its ports: the recorder and `repair` (a request's coroutine)."""

    def __init__(self, recorder: Recorder, *, repair: Callable[[RequestRepair], Coroutine[Any, Any, None]]) -> None:
        self.recorder, self.repair = recorder, repair
        self.queues: dict[str, asyncio.Queue[VehicleAction]] = {}
        self.tasks: list[asyncio.Task[Any]] = []
        self.finished: asyncio.Future[str] | None = None
        self.stopping = False  # no repair is started from now on

    def dispatch(self, actions: Sequence[Action]) -> None:
        # journal first, then say it (the recorder): a crash never loses what stdout showed
        for a in self.recorder.take(actions):
            if isinstance(a, Finished):
                if self.finished is not None and not self.finished.done():
                    self.finished.set_result(a.status)
            elif isinstance(a, RequestRepair):
                if not self.stopping:
                    self.spawn(self.repair(a))
            else:
                self.queues[a.vehicle].put_nowait(a)

    def spawn(self, work: Coroutine[Any, Any, Any]) -> None:
        """A task of the run's, cancelled when it stops."""
        self.tasks.append(asyncio.get_running_loop().create_task(work))

    async def drain(self) -> None:
        """Until every vehicle's queue is carried out (the first uploads)."""
        await asyncio.gather(*(q.join() for q in self.queues.values()))

    async def stop(self) -> None:
        self.stopping = True
        while self.tasks:
            tasks, self.tasks = self.tasks, []
            for t in tasks:
                t.cancel()
            for t in tasks:
                with contextlib.suppress(asyncio.CancelledError, Exception):
                    await t


class VehicleActions:
    """The controller's vehicle actions carried out over the links, one vehicle's in order. It owns what is
    known to be on board (`onboard`: vehicle -> digest of the plan items it holds, verified; the start gate)
    and why an upload failed; its ports: the fleet's links, the recorder, the `controller`, `feed` an
    observation back, `dispatch`, `leave` (make vehicles safe) and the clock."""

    def __init__(
        self,
        fleet: FleetLinks,
        recorder: Recorder,
        *,
        controller: Callable[[], Controller | None],
        feed: Callable[[Observation], None],
        dispatch: Callable[[Sequence[Action]], None],
        leave: Callable[[str, list[str]], Awaitable[object]],
        live: Callable[[], bool],
        now: Callable[[], float],
        verify: bool,
        upload_progress: Callable[[str, int, int], None] | None,
    ) -> None:
        self.fleet, self.recorder, self._controller = fleet, recorder, controller
        self.feed, self.dispatch, self.leave, self.live, self.now = feed, dispatch, leave, live, now
        self.verify, self.upload_progress = verify, upload_progress
        self.onboard: dict[str, str] = {}
        self.claims = ClaimHold(fleet, record=recorder.record, now=now)
        self.upload_errors: dict[str, str] = {}  # vehicle -> why its last upload failed

    @property
    def controller(self) -> Controller:
        ctrl = self._controller()
        assert ctrl is not None, "a vehicle action before the controller"
        return ctrl

    async def worker(self, v: str, q: asyncio.Queue[VehicleAction]) -> None:
        while True:
            action = await q.get()
            try:
                await self.execute(action)
            except LinkError as e:
                self.feed(ActionFailed(vehicle=v, action=type(action).__name__, error=f"{e.title}: {e}"))
                if isinstance(action, Upload) and self.live():
                    await self._upload_lost(v, q, action, e)
            finally:
                q.task_done()

    async def _upload_lost(self, v: str, q: asyncio.Queue[VehicleAction], a: Upload, e: LinkError) -> None:
        """A mid-mission upload failed: what the vehicle holds is not the plan's, so the release and the AUTO
        queued after the upload must not go out; the vehicle leaves the plan (an event: the repair plans
        without it) and is made safe."""
        while not q.empty():
            q.get_nowait()
            q.task_done()
        why = f"version {a.version} not on board ({e.title}: {e})"
        self.dispatch(self.controller.operator.out_of_plan(v, why, self.now()))
        await self.leave(f"{v}: its mission on board is not the plan's", [v])

    async def execute(self, a: VehicleAction) -> None:
        v = a.vehicle
        link = self.fleet.link(v)
        sysid = self.fleet.sysid[v]
        ctrl = self.controller
        if v in ctrl.progress.lost and (not isinstance(a, SetMode) or ctrl.unreachable(v)):
            return  # a SetMode goes to a lost vehicle only if it hears (left AUTO by itself, heard again)
        if isinstance(a, SetCurrent):
            await link.mission.jump(sysid, a.seq)  # acknowledged (see Link.jump)
            self.feed(CurrentSet(vehicle=v, seq=a.seq))
        elif isinstance(a, SetMode):
            self.feed(ModeCommanded(vehicle=v, mode=a.mode))  # before: its heartbeat may beat set_mode's return
            await link.command.set_mode(sysid, a.mode)
        elif isinstance(a, PauseVehicle):
            await (link.mission.resume(sysid) if a.resume else link.mission.pause(sysid))
        elif isinstance(a, Upload):
            if not self.live():  # a first upload: to the vehicle, not to whichever address claimed its sysid first
                await self.claims.settled(v)
            started = time.perf_counter()
            ok, error = True, None
            progress = None
            if self.upload_progress is not None:

                def progress(ev, v=v, report=self.upload_progress):
                    report(v, ev.done, ev.total)

            try:
                if a.partial and link.vehicles.firmware(sysid).partial_writes:
                    await link.mission.write_partial(sysid, a.items, progress=progress)
                elif a.partial:  # PX4 takes no partial writes: the version's whole mission goes up
                    await link.mission.upload(sysid, self.controller.plan.items[v], progress=progress)
                else:
                    await link.mission.upload(sysid, a.items, progress=progress)
                if self.verify:
                    await link.mission.verify(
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
                self.recorder.record(
                    Uploaded(
                        time=self.now(),
                        vehicle=v,
                        version=a.version,
                        partial=a.partial,
                        items=len(a.items),
                        first=a.items[0].seq if a.items else None,
                        ok=ok,
                        error=error,
                        seconds=round(time.perf_counter() - started, 3),
                    )
                )
                if self.recorder.journal:
                    self.recorder.journal.upload(
                        time=self.now(),
                        version=a.version,
                        vehicle=v,
                        partial=a.partial,
                        items=len(a.items),
                        digest=a.digest,
                        ok=ok,
                        error=error,
                    )
