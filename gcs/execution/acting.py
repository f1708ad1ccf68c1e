"""Actions out: records to the journal and the output, vehicle actions to one worker queue per vehicle."""

from __future__ import annotations

import asyncio
import time
from dataclasses import asdict

from gcs.execution import resume
from gcs.execution.controller import Controller
from gcs.execution.records import (
    Aborted,
    ApprovalNeeded,
    EventRecord,
    Fired,
    OperatorCommand,
    PlanRecord,
    RepairRequested,
    RunFinished,
    Uploaded,
)
from gcs.execution.signals import (
    Action,
    ActionFailed,
    CurrentSet,
    Finished,
    ModeCommanded,
    PauseVehicle,
    Record,
    RequestRepair,
    SetCurrent,
    SetMode,
    Upload,
)
from vehicles.link import LinkError

# the records after which the controller's state is saved for a resume
SAVED_AFTER = (Fired, PlanRecord, EventRecord, RepairRequested, ApprovalNeeded, OperatorCommand, Aborted)


class Acting:
    """Mixed into Runner: what the controller asks for, carried out."""

    def _dispatch(self, actions: list[Action]) -> None:
        # journal first, then say it: a crash never loses what stdout showed
        # the controller's finished record is written last, once `run` has made the fleet safe
        for a in actions:
            if isinstance(a, RunFinished) and self._final is None:
                self._final = a
        actions = [a for a in actions if not isinstance(a, RunFinished)]
        records = [a for a in actions if isinstance(a, Record)]
        for r in records:
            self._journal_record(r)
        if any(isinstance(r, SAVED_AFTER) for r in records):
            self._save_state()
        for r in records:
            self.emit(r)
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
        self.emit(r)

    def _journal_record(self, r: Record) -> None:
        if self.journal is None or not self._journaling:
            return
        if isinstance(r, Fired):
            self.journal.firing(r.version, r.transition, r.time)
        elif isinstance(r, PlanRecord) and self.controller is not None:
            self._journal_plan(self.controller, r.time, r.why)
        self.journal.record(r)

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
            await link.mission.jump(sysid, a.seq)  # acknowledged (see link.mission.jump)
            self._feed(CurrentSet(vehicle=v, seq=a.seq))
        elif isinstance(a, SetMode):
            self._feed(ModeCommanded(vehicle=v, mode=a.mode))  # before: its heartbeat may beat set_mode's return
            await link.command.set_mode(sysid, a.mode)
        elif isinstance(a, PauseVehicle):
            await (link.mission.resume(sysid) if a.resume else link.mission.pause(sysid))
        elif isinstance(a, Upload):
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
                if self.config.verify:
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
                self._record(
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
