"""What a run writes down: one frozen dataclass per record kind, for the journal, `gcs run`'s JSON lines,
`--events` and the console's log.

`to_json()` gives the line: `{"type": KIND, "time": …, **fields}`, the fields in declaration order, under
their JSON key (`key=`), those with OMIT metadata left out while None. `from_json()` reads a line back
(the journal, a journal written before the records were typed): by "type", and where one kind has several
shapes (an `event`, a `plan`), by the keys the line has. A type it does not know is an `OtherRecord`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import MISSING, dataclass, field, fields
from typing import Any, ClassVar

OMIT = {"omit": True}  # field metadata: left out of the JSON while None (the line had no such key)


def key(name: str, default: Any = MISSING, *, omit: bool = False) -> Any:
    """A field whose JSON key is not a Python name (`class`) or is taken (`kind` is the record's own);
    `omit`: left out while None, as `opt()`."""
    return field(default=default, metadata={"key": name, "omit": omit})


@dataclass(frozen=True, kw_only=True)
class Record:
    """A line for the journal, stdout and --events: its KIND and JSON-ready fields."""

    KIND: ClassVar[str] = ""
    time: float

    @property
    def kind(self) -> str:
        return self.KIND

    @property
    def data(self) -> dict[str, Any]:
        """The line's fields without type and time (what the journal's events table keeps)."""
        out: dict[str, Any] = {}
        for f in fields(self):
            if f.name == "time":
                continue
            value = getattr(self, f.name)
            if value is None and f.metadata.get("omit"):
                continue
            out[f.metadata.get("key", f.name)] = value
        return out

    def to_json(self) -> dict[str, Any]:
        return {"type": self.kind, "time": round(self.time, 3), **self.data}

    @classmethod
    def of(cls, time: float, data: Mapping[str, Any]) -> Record:
        """The record from its JSON fields (keys as in the line); TypeError for a key it does not have."""
        names = {f.metadata.get("key", f.name): f.name for f in fields(cls) if f.name != "time"}
        unknown = set(data) - set(names)
        if unknown:
            raise TypeError(f"{cls.__name__}: no field {', '.join(sorted(unknown))}")
        return cls(time=time, **{names[k]: v for k, v in data.items()})

    @classmethod
    def fits(cls, data: Mapping[str, Any]) -> bool:
        """Whether a line's fields are this class's shape: every required key there, no key it lacks."""
        keys = {f.metadata.get("key", f.name): f for f in fields(cls) if f.name != "time"}
        required = {k for k, f in keys.items() if f.default is MISSING and f.default_factory is MISSING}
        return required <= set(data) <= set(keys)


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


# -- events ----------------------------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class EventRecord(Record):
    """Something happened: `id` numbers the events that are diagnosed (None: said, not diagnosed)."""

    KIND: ClassVar[str] = "event"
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
class Diagnosed(Record):
    """The diagnosis of event `id` (gcs.execution.diagnosis.Diagnosis.to_json)."""

    KIND: ClassVar[str] = "diagnosis"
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
class ContingencyAdopted(Record):
    KIND: ClassVar[str] = "contingency"
    id: int
    event: str


@dataclass(frozen=True, kw_only=True)
class ContingencyStale(Record):
    KIND: ClassVar[str] = "contingency_stale"
    id: int
    event: str
    why: str


@dataclass(frozen=True, kw_only=True)
class RepairRequested(Record):
    """A repair asked for, with the execution state it starts from (gcs.execution.resume.state_json)."""

    KIND: ClassVar[str] = "repair_request"
    id: int
    now: float
    done: list[str]
    running: list[str]
    positions: dict[str, list[float]]
    at_point: dict[str, str]
    consumed: dict[str, dict[str, float]]


@dataclass(frozen=True, kw_only=True)
class Repaired(Record):
    KIND: ClassVar[str] = "repair"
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
class RepairIgnored(Record):
    KIND: ClassVar[str] = "repair_ignored"
    id: int


@dataclass(frozen=True, kw_only=True)
class ApprovalNeeded(Record):
    KIND: ClassVar[str] = "approval_needed"
    id: int


@dataclass(frozen=True, kw_only=True)
class Approved(Record):
    KIND: ClassVar[str] = "approved"
    id: int


@dataclass(frozen=True, kw_only=True)
class Rejected(Record):
    """The operator refused repair `id`: `holding` keep holding in `modes`, out of the plan."""

    KIND: ClassVar[str] = "rejected"
    id: int
    holding: list[str]
    modes: dict[str, str]


@dataclass(frozen=True, kw_only=True)
class RepairFailed(Record):
    KIND: ClassVar[str] = "repair_failed"
    id: int
    scratch: bool
    error: str


@dataclass(frozen=True, kw_only=True)
class RepairResolved(Record):
    """An approved repair solved again from where the fleet was after `waited` mission seconds."""

    KIND: ClassVar[str] = "repair_resolved"
    id: int
    waited: float


@dataclass(frozen=True, kw_only=True)
class ReplanRequested(Record):
    """The operator asked for a replan: of what they named (`scope`: a task, vehicle or subteam) or all."""

    KIND: ClassVar[str] = "replan_request"
    why: str
    scope: list[str] | None = field(default=None, metadata=OMIT)


@dataclass(frozen=True, kw_only=True)
class ReplanFailed(Record):
    KIND: ClassVar[str] = "replan_failed"
    why: str
    error: str


# -- the operator and safety ------------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class Paused(Record):
    KIND: ClassVar[str] = "pause"
    vehicles: list[str]
    skipped: dict[str, str] | None = field(default=None, metadata=OMIT)


@dataclass(frozen=True, kw_only=True)
class Continued(Record):
    KIND: ClassVar[str] = "resume"
    vehicles: list[str]


@dataclass(frozen=True, kw_only=True)
class OperatorCommand(Record):
    """The operator's hold / RTL / land / disarm while the mission runs (`modes`: the mode each is put in)."""

    KIND: ClassVar[str] = "operator"
    command: str
    vehicles: list[str]
    modes: dict[str, str]


@dataclass(frozen=True, kw_only=True)
class Aborted(Record):
    KIND: ClassVar[str] = "abort"
    vehicles: list[str]
    mode: str | None


@dataclass(frozen=True, kw_only=True)
class SafetyDone(Record):
    """What was done to make vehicles safe (gcs.safety.SafetyReport.to_json)."""

    KIND: ClassVar[str] = "safety"
    command: str
    why: str
    ok: bool
    vehicles: list[dict[str, Any]]


@dataclass(frozen=True, kw_only=True)
class Disarmed(Record):
    KIND: ClassVar[str] = "disarmed"
    vehicle: str
    why: str


@dataclass(frozen=True, kw_only=True)
class OtherRecord(Record):
    """A line of a type this version does not know (a newer journal): kept as it was."""

    type: str
    fields_: dict[str, Any] = field(default_factory=dict)

    @property
    def kind(self) -> str:
        return self.type

    @property
    def data(self) -> dict[str, Any]:
        return dict(self.fields_)


# every record class by KIND, the most specific shape first where a kind has several
KINDS: dict[str, tuple[type[Record], ...]] = {}
for _cls in (
    AdoptedPlan,
    PlanRecord,
    Uploaded,
    UploadSkipped,
    FenceUploaded,
    Branches,
    Contingencies,
    Started,
    NotStarted,
    RunResumed,
    Fired,
    SendFailed,
    Warned,
    TimeLimit,
    PeerAccepted,
    RunFinished,
    Detected,
    Queued,
    Notice,
    OutcomeEvent,
    Diagnosed,
    ContingencyAdopted,
    ContingencyStale,
    RepairRequested,
    Repaired,
    RepairIgnored,
    ApprovalNeeded,
    Approved,
    Rejected,
    RepairFailed,
    RepairResolved,
    ReplanRequested,
    ReplanFailed,
    Paused,
    Continued,
    OperatorCommand,
    Aborted,
    SafetyDone,
    Disarmed,
):
    KINDS[_cls.KIND] = (*KINDS.get(_cls.KIND, ()), _cls)


def from_json(line: Mapping[str, Any]) -> Record:
    """A record from its JSON line (or a journal row as `Journal.events` gives it); never raises for a
    line of an unknown type or shape: that is an OtherRecord."""
    kind = str(line.get("type", "?"))
    time = float(line.get("time") or 0.0)
    data = {k: v for k, v in line.items() if k not in ("type", "time")}
    for cls in KINDS.get(kind, ()):
        if cls.fits(data):
            return cls.of(time, data)
    return OtherRecord(time=time, type=kind, fields_=data)
