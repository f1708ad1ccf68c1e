"""Each runner record as the console takes it: a log line, and what it changes in the ConsoleState."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from typing import Any

from gcs.console.live.wording import record_line
from gcs.console.model import ConsoleState, EventRow, ProposalStatus, RepairProposal, UploadProgress
from gcs.console.state_store import StateStore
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

_ENDS_ACTIVITY = (Repaired, RepairFailed, ContingencyAdopted, PlanRecord, ReplanFailed, RunFinished)


class RecordLog:
    """The Runner's `emit`: applies a record to the store, then lets the others know (refresh, faults, caller)."""

    def __init__(
        self,
        store: StateStore,
        *,
        live: Callable[[], bool],
        resolved: Callable[[Record], RepairProposal | None],
        refresh: Callable[[], None],
        faults: Callable[[dict[str, Any], ConsoleState], None],
        on_record: Callable[[dict[str, Any]], None] | None = None,
    ) -> None:
        self.store, self.live, self.resolved, self.refresh = store, live, resolved, refresh
        self.faults, self.on_record = faults, on_record

    def emit(self, record: Record) -> None:
        if self.on_record is not None:
            self.on_record(record.to_json())
        line = record_line(record)
        resolved = self.resolved(record)
        t = record.time if self.live() else None

        def change(s: ConsoleState) -> ConsoleState:
            s = _applied(s, record)
            if resolved is not None:
                s = replace(
                    s,
                    proposals=tuple(
                        replace(resolved, status=p.status) if p.id == resolved.id else p for p in s.proposals
                    ),
                )
            if line is not None:
                s = replace(s, events=(*s.events, EventRow(time=t, kind=line[0], text=line[1], severity=line[2])))
            return s

        self.store.update(change)
        self.refresh()
        self.faults(record.to_json(), self.store.state)


def _applied(s: ConsoleState, record: Record) -> ConsoleState:
    """What the record itself changes: uploads, late tasks, blocked roads, proposals decided, the activity."""
    match record:
        case Uploaded(vehicle=v, items=n, ok=ok, error=error) if v:
            s = replace(s, uploads={**s.uploads, v: UploadProgress(done=n if ok else 0, total=n, failed=error)})
        case Detected(what="late", task=task) if task:
            s = replace(s, late_tasks=s.late_tasks | {task})
        case Detected(what="road_blocked", road=road) if road and tuple(road) not in s.blocked:
            s = replace(s, blocked=(*s.blocked, (road[0], road[1])))
        case Approved(id=rid) | Rejected(id=rid):
            pid = f"r{rid}"
            status: ProposalStatus = "approved" if isinstance(record, Approved) else "rejected"
            s = replace(s, proposals=tuple(replace(p, status=status) if p.id == pid else p for p in s.proposals))
    if isinstance(record, RepairRequested | ReplanRequested):
        return replace(s, activity="repairing…" if isinstance(record, RepairRequested) else "re-planning…")
    if isinstance(record, _ENDS_ACTIVITY):
        return replace(s, activity=None)
    return s
