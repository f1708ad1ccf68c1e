"""Records of events, their diagnosis, the repair lifecycle and the operator's replan."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from gcs.execution.records.base import OMIT, Record, key

# -- events ----------------------------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class EventRecord(Record, kind="event", register=False):
    """Something happened: `id` numbers the events that are diagnosed (None: said, not diagnosed)."""

    id: int | None
    what: str = key("kind")


@dataclass(frozen=True, kw_only=True)
class Detected(EventRecord):
    """An event the monitor detected, with its diagnosis's class and name."""

    vehicle: str | None
    service: str | None
    task: str | None
    road: list[str] | None
    detail: str
    event_class: str = key("class")
    event: str | None


@dataclass(frozen=True, kw_only=True)
class Queued(EventRecord):
    """An event detected while a repair is under way: diagnosed once the repair is adopted."""

    vehicle: str | None
    detail: str
    queued: bool  # always True: the key says the event waits


@dataclass(frozen=True, kw_only=True)
class Notice(EventRecord):
    """A change said for the operator (sensors healthy again, a lost vehicle back), not diagnosed."""

    vehicle: str | None
    event_class: str | None = key("class", None, omit=True)
    detail: str


@dataclass(frozen=True, kw_only=True)
class OutcomeEvent(EventRecord):
    """A predicted event's outcome: its branch taken (class predicted), or none in the plan (detail)."""

    what: str = key("kind", "outcome")
    event: str
    detail: str | None = field(default=None, metadata=OMIT)
    event_class: str | None = key("class", None, omit=True)


# -- diagnosis and repair ---------------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class Diagnosed(Record, kind="diagnosis"):
    """The diagnosis of event `id` (gcs.execution.diagnosis.Diagnosis.to_json)."""

    id: int
    event_class: str = key("class")
    event: str | None
    failure: dict[str, Any]
    vehicles: list[str]
    direct: list[str]
    downstream: list[str]
    halted: list[str]
    where: dict[str, Any]


@dataclass(frozen=True, kw_only=True)
class ContingencyAdopted(Record, kind="contingency"):
    id: int
    event: str


@dataclass(frozen=True, kw_only=True)
class ContingencyStale(Record, kind="contingency_stale"):
    id: int
    event: str
    why: str


@dataclass(frozen=True, kw_only=True)
class RepairRequested(Record, kind="repair_request"):
    """A repair asked for, with the execution state it starts from (gcs.execution.resume.state_json)."""

    id: int
    now: float
    done: list[str]
    running: list[str]
    positions: dict[str, list[float]]
    at_point: dict[str, str]
    consumed: dict[str, dict[str, float]]


@dataclass(frozen=True, kw_only=True)
class Repaired(Record, kind="repair"):
    id: int
    scratch: bool
    level: int
    node: str | None
    scope_tasks: list[str]
    scope_vehicles: list[str]
    changed_tasks: list[str]
    changed_vehicles: list[str]
    dropped: list[str]
    seconds: float
    attempts: list[list[Any]]
    widened: list[list[Any]]


@dataclass(frozen=True, kw_only=True)
class RepairIgnored(Record, kind="repair_ignored"):
    id: int


@dataclass(frozen=True, kw_only=True)
class ApprovalNeeded(Record, kind="approval_needed"):
    id: int


@dataclass(frozen=True, kw_only=True)
class Approved(Record, kind="approved"):
    id: int


@dataclass(frozen=True, kw_only=True)
class Rejected(Record, kind="rejected"):
    """The operator refused repair `id`: `holding` keep holding in `modes`, out of the plan."""

    id: int
    holding: list[str]
    modes: dict[str, str]


@dataclass(frozen=True, kw_only=True)
class RepairFailed(Record, kind="repair_failed"):
    id: int
    scratch: bool
    error: str


@dataclass(frozen=True, kw_only=True)
class RepairResolved(Record, kind="repair_resolved"):
    """An approved repair solved again from where the fleet was after `waited` mission seconds."""

    id: int
    waited: float


@dataclass(frozen=True, kw_only=True)
class ReplanRequested(Record, kind="replan_request"):
    """The operator asked for a replan: of what they named (`scope`: a task, vehicle or subteam) or all."""

    why: str
    scope: list[str] | None = field(default=None, metadata=OMIT)


@dataclass(frozen=True, kw_only=True)
class ReplanFailed(Record, kind="replan_failed"):
    why: str
    error: str
