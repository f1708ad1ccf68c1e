"""What the console shows of a live fleet: the link registries and the runner's snapshot read every
REFRESH_S, and each runner record as a log line and what it changes in the ConsoleState."""

from __future__ import annotations

import asyncio
import time
from dataclasses import replace
from typing import Any

from gcs.console.live.wording import record_line
from gcs.console.model import ConsoleState, EventRow, UploadProgress, VehicleMessage, VehicleRow, vehicle_messages
from gcs.execution.records import (
    Approved,
    ContingencyAdopted,
    Detected,
    PlanRecord,
    Record,
    Rejected,
    Repaired,
    RepairFailed,
    RepairRequested,
    ReplanFailed,
    ReplanRequested,
    RunFinished,
    Uploaded,
)
from missions.errors import ElaiaError

REFRESH_S = 0.5  # the fleet table, items and marking are read this often (and after every record)


class Watching:
    """Mixed into LiveBackend: the state it publishes, from telemetry and records (on the runner loop)."""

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

    def _emit(self, record: Record) -> None:
        """The Runner's sink (runner thread): a log line, and what the record changes."""
        if self.on_record is not None:
            self.on_record(record.to_json())
        live = self.runner is not None and self.runner.live
        line = record_line(record)
        resolved = self._resolved_proposal(record)

        def change(s: ConsoleState) -> ConsoleState:
            match record:
                case Uploaded(vehicle=v, items=n, ok=ok, error=error) if v:
                    up = UploadProgress(done=n if ok else 0, total=n, failed=error)
                    s = replace(s, uploads={**s.uploads, v: up})
                case Detected(what="late", task=task) if task:
                    s = replace(s, late_tasks=s.late_tasks | {task})
                case Detected(what="road_blocked", road=road) if road and tuple(road) not in s.blocked:
                    s = replace(s, blocked=(*s.blocked, tuple(road)))
                case Approved(id=rid) | Rejected(id=rid):
                    pid, status = f"r{rid}", record.kind
                    s = replace(
                        s, proposals=tuple(replace(p, status=status) if p.id == pid else p for p in s.proposals)
                    )
            if resolved is not None:
                s = replace(
                    s,
                    proposals=tuple(
                        replace(resolved, status=p.status) if p.id == resolved.id else p for p in s.proposals
                    ),
                )
            if isinstance(record, RepairRequested | ReplanRequested):
                s = replace(s, activity="repairing…" if isinstance(record, RepairRequested) else "re-planning…")
            elif isinstance(
                record, Repaired | RepairFailed | ContingencyAdopted | PlanRecord | ReplanFailed | RunFinished
            ):
                s = replace(s, activity=None)
            if line is not None:
                t = record.time if live else None
                s = replace(s, events=(*s.events, EventRow(time=t, kind=line[0], text=line[1], severity=line[2])))
            return s

        self._update(change)
        self._refresh()
        if self.fault_source is not None:
            note = self.fault_source.on_record(record.to_json(), self._state)
            if note:
                self._log("fault", note, "warning")
