"""Records of the plan, its uploads, the start and the run's execution and end."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

from gcs.execution.records.base import OMIT, Record

# -- the plan and its uploads --------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class PlanRecord(Record):
    """A plan version: its schedule, what it dropped, each vehicle's digest."""

    KIND: ClassVar[str] = "plan"
    version: int
    why: str
    objective: Any
    makespan: Any
    tasks: dict[str, Any]
    dropped: list[str]
    digests: dict[str, str]


@dataclass(frozen=True, kw_only=True)
class AdoptedPlan(PlanRecord):
    """A plan switched to mid-mission (a repair, a contingency, a branch, the operator's replan)."""

    event: int | None
    uploaded: list[str]
    resumed: list[str]
    untouched: list[str]


@dataclass(frozen=True, kw_only=True)
class Uploaded(Record):
    KIND: ClassVar[str] = "upload"
    vehicle: str
    version: int
    partial: bool
    items: int
    first: int | None
    ok: bool
    error: str | None
    seconds: float


@dataclass(frozen=True, kw_only=True)
class UploadSkipped(Record):
    KIND: ClassVar[str] = "upload_skipped"
    vehicle: str
    version: int
    digest: str | None
    why: str


@dataclass(frozen=True, kw_only=True)
class FenceUploaded(Record):
    KIND: ClassVar[str] = "fence_upload"
    vehicle: str
    what: str  # fence | rally
    items: int
    ok: bool
    error: str | None


@dataclass(frozen=True, kw_only=True)
class Branches(Record):
    """The predicted events the plan holds a branch for."""

    KIND: ClassVar[str] = "branches"
    events: list[str]


@dataclass(frozen=True, kw_only=True)
class Contingencies(Record):
    """The identified events a repair was prepared for before the start."""

    KIND: ClassVar[str] = "contingencies"
    events: list[str]


# -- start and execution --------------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class Started(Record):
    KIND: ClassVar[str] = "started"
    vehicle: str


@dataclass(frozen=True, kw_only=True)
class NotStarted(Record):
    KIND: ClassVar[str] = "not_started"
    vehicle: str
    why: str


@dataclass(frozen=True, kw_only=True)
class RunResumed(Record):
    KIND: ClassVar[str] = "resumed"
    version: int
    fired: int
    done: list[str]


@dataclass(frozen=True, kw_only=True)
class Fired(Record):
    """A synchronisation transition fired: the tasks it ends and starts."""

    KIND: ClassVar[str] = "firing"
    version: int
    transition: str
    planned: float | None
    vehicles: list[str]
    finished: list[str]
    started: list[str]


@dataclass(frozen=True, kw_only=True)
class SendFailed(Record):
    """An action sent to a vehicle failed on the wire."""

    KIND: ClassVar[str] = "action_failed"
    vehicle: str
    action: str
    error: str


@dataclass(frozen=True, kw_only=True)
class Warned(Record):
    KIND: ClassVar[str] = "warning"
    vehicle: str | None = field(default=None, metadata=OMIT)
    detail: str
    vehicles: list[str] | None = field(default=None, metadata=OMIT)


@dataclass(frozen=True, kw_only=True)
class TimeLimit(Record):
    KIND: ClassVar[str] = "time_limit"
    seconds: float


@dataclass(frozen=True, kw_only=True)
class PeerAccepted(Record):
    KIND: ClassVar[str] = "peer_accepted"
    vehicle: str
    sysid: int
    detail: str
    old: str | None = field(default=None, metadata=OMIT)
    new: str | None = field(default=None, metadata=OMIT)


@dataclass(frozen=True, kw_only=True)
class RunFinished(Record):
    """The last record of a run: complete, aborted, failed, interrupted or start_failed."""

    KIND: ClassVar[str] = "finished"
    status: str
    why: str | None = field(default=None, metadata=OMIT)
    version: int | None = field(default=None, metadata=OMIT)
    done: list[str] | None = field(default=None, metadata=OMIT)
