"""Records of the plan, its uploads, the start and the run's execution and end."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from gcs.execution.records.base import OMIT, Record

# -- the plan and its uploads --------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class PlanRecord(Record, kind="plan"):
    """A plan version: its schedule, what it dropped, each vehicle's digest."""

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
class Uploaded(Record, kind="upload"):
    vehicle: str
    version: int
    partial: bool
    items: int
    first: int | None
    ok: bool
    error: str | None
    seconds: float


@dataclass(frozen=True, kw_only=True)
class UploadSkipped(Record, kind="upload_skipped"):
    vehicle: str
    version: int
    digest: str | None
    why: str


@dataclass(frozen=True, kw_only=True)
class FenceUploaded(Record, kind="fence_upload"):
    vehicle: str
    what: str  # fence | rally
    items: int
    ok: bool
    error: str | None


@dataclass(frozen=True, kw_only=True)
class Branches(Record, kind="branches"):
    """The predicted events the plan holds a branch for."""

    events: list[str]


@dataclass(frozen=True, kw_only=True)
class Contingencies(Record, kind="contingencies"):
    """The identified events a repair was prepared for before the start."""

    events: list[str]


# -- start and execution --------------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class Started(Record, kind="started"):
    vehicle: str


@dataclass(frozen=True, kw_only=True)
class NotStarted(Record, kind="not_started"):
    vehicle: str
    why: str


@dataclass(frozen=True, kw_only=True)
class RunResumed(Record, kind="resumed"):
    version: int
    fired: int
    done: list[str]


@dataclass(frozen=True, kw_only=True)
class Fired(Record, kind="firing"):
    """A synchronisation transition fired: the tasks it ends and starts."""

    version: int
    transition: str
    planned: float | None
    vehicles: list[str]
    finished: list[str]
    started: list[str]


@dataclass(frozen=True, kw_only=True)
class PhotoRecord(Record, kind="photo"):
    """A vehicle's own report of a picture: the task it is evidence for (None: no task awaited one), and
    whether that task is done with it."""

    vehicle: str
    message: str
    task: str | None
    done: bool


@dataclass(frozen=True, kw_only=True)
class SendFailed(Record, kind="action_failed"):
    """An action sent to a vehicle failed on the wire."""

    vehicle: str
    action: str
    error: str


@dataclass(frozen=True, kw_only=True)
class Warned(Record, kind="warning"):
    vehicle: str | None = field(default=None, metadata=OMIT)
    detail: str
    vehicles: list[str] | None = field(default=None, metadata=OMIT)


@dataclass(frozen=True, kw_only=True)
class Failsafes(Record, kind="failsafe"):
    """The pre-flight check: what the vehicle will do if this GCS is lost (`line`), a warning when nothing."""

    vehicle: str
    line: str
    warning: bool
    params: dict[str, float | None]


@dataclass(frozen=True, kw_only=True)
class MissionChangedElsewhere(Record, kind="mission_changed"):
    """Another GCS (through `--out`) touched the vehicle's mission: what is on board may not be the plan's."""

    vehicle: str
    by: int  # that GCS's sysid
    out: str  # the --out URL it came through
    what: str
    written: bool  # the vehicle accepted a new list (or cleared its own)


@dataclass(frozen=True, kw_only=True)
class TimeLimit(Record, kind="time_limit"):
    seconds: float


@dataclass(frozen=True, kw_only=True)
class PeerAccepted(Record, kind="peer_accepted"):
    vehicle: str
    sysid: int
    detail: str
    old: str | None = field(default=None, metadata=OMIT)
    new: str | None = field(default=None, metadata=OMIT)


@dataclass(frozen=True, kw_only=True)
class PeerConflicted(Record, kind="peer_conflict"):
    """Two addresses claim a vehicle's sysid before its first upload: nothing is uploaded to it until the
    operator says which one is the vehicle (`accept NAME` for the claimant, `accept NAME HOST:PORT`)."""

    vehicle: str
    sysid: int
    bound: str
    claimant: str
    detail: str


@dataclass(frozen=True, kw_only=True)
class RunFinished(Record, kind="finished"):
    """The last record of a run: complete, aborted, failed, interrupted or start_failed."""

    status: str
    why: str | None = field(default=None, metadata=OMIT)
    version: int | None = field(default=None, metadata=OMIT)
    done: list[str] | None = field(default=None, metadata=OMIT)
