"""What every sans-IO protocol operation shares: its timeouts, its target, its steps and events."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any, Protocol

from pymavlink.dialects.v20 import ardupilotmega as mavlink


@dataclass(frozen=True, kw_only=True)
class ProtocolTimeouts:
    """Timeouts (seconds) and retries; the defaults are the MAVLink mission protocol's."""

    ack_timeout: float = 1.5
    item_timeout: float = 0.25
    retries: int = 5
    arm_timeout: float = 60.0  # ArduPilot refuses arming for tens of seconds after boot
    arm_retry_interval: float = 1.0

    def __post_init__(self) -> None:
        if self.ack_timeout <= 0 or self.item_timeout <= 0 or self.retries < 0:
            raise ValueError("timeouts must be positive and retries non-negative")

    @property
    def item_retries(self) -> int:
        """Re-sends allowed mid-transfer: as many item timeouts as fit in `retries` ack timeouts.

        Under 20% loss each way a round trip fails 36% of the time; five 250 ms tries alone
        would give a 100-item upload a few percent chance of failing for nothing.
        """
        return self.retries * max(1, round(self.ack_timeout / self.item_timeout))


DEFAULT_TIMEOUTS = ProtocolTimeouts()


@dataclass(frozen=True, kw_only=True)
class Target:
    """The vehicle component an operation talks to."""

    system: int
    component: int = mavlink.MAV_COMP_ID_AUTOPILOT1


@dataclass(frozen=True, kw_only=True)
class Progress:
    """`done` of `total` units (items) of an operation are through."""

    op: str
    done: int
    total: int


@dataclass(frozen=True, kw_only=True)
class Done:
    """The operation finished; `value` is its result (items read back, stats, MAV_RESULT name)."""

    op: str
    value: Any = None


class FailedKind(StrEnum):
    """Why an operation gave up (a `str`: compared with, and said as, the plain word)."""

    TIMEOUT = "timeout"  # the vehicle did not answer in time, retries spent
    REJECTED = "rejected"  # the vehicle said no
    INVALID = "invalid"  # the vehicle's answer cannot be right (e.g. a read-back item no MISSION_ITEM_INT holds)


@dataclass(frozen=True, kw_only=True)
class Failed:
    """The operation gave up: `kind` says how; `result` the MAVLink result name."""

    op: str
    kind: FailedKind
    message: str
    result: str | None = None
    reason: str | None = None  # e.g. the vehicle's STATUSTEXT "Arm: ..." explaining a refusal

    def __post_init__(self) -> None:
        # the operations pass the plain word; a word outside the vocabulary is refused here
        object.__setattr__(self, "kind", FailedKind(self.kind))


Event = Progress | Done | Failed


@dataclass(frozen=True, kw_only=True)
class Step:
    """What an operation wants after one input: messages to send, events to report."""

    send: tuple = ()
    events: tuple[Event, ...] = ()

    def __add__(self, other: Step) -> Step:
        return Step(send=self.send + other.send, events=self.events + other.events)


NOTHING = Step()


class Operation(Protocol):
    """A sans-IO protocol exchange with one vehicle component."""

    name: str
    end: Ending  # how it ended, if it has (`end.finished`)

    def start(self, now: float) -> Step: ...

    def receive(self, msg: Any, now: float) -> Step: ...

    def tick(self, now: float) -> Step: ...


class Ending:
    """How an operation ends, once: done with its value, refused by the vehicle, or timed out; each gives the
    Step that reports it. Every operation holds one, so the endings are written here only."""

    def __init__(self, op: str) -> None:
        self.op = op
        self.finished = False

    def report(self, event: Done | Failed, *, send: tuple = ()) -> Step:
        """End with `event` (one made elsewhere, e.g. by an inner operation), after sending `send`."""
        self.finished = True
        return Step(send=send, events=(event,))

    def done(self, value: Any = None, *, send: tuple = ()) -> Step:
        return self.report(Done(op=self.op, value=value), send=send)

    def refused(self, message: str, *, result: str | None, reason: str | None = None) -> Step:
        return self.report(Failed(op=self.op, kind=FailedKind.REJECTED, message=message, result=result, reason=reason))

    def timed_out(self, message: str, *, reason: str | None = None) -> Step:
        return self.report(Failed(op=self.op, kind=FailedKind.TIMEOUT, message=message, reason=reason))

    def invalid(self, message: str) -> Step:
        """End because the vehicle sent what no mission can be (an item beyond MISSION_ITEM_INT, a count
        beyond what a read-back takes)."""
        return self.report(Failed(op=self.op, kind=FailedKind.INVALID, message=message))


def enum_name(enum: str, value: int) -> str:
    """The dialect's name for an enum value (e.g. MAV_MISSION_RESULT 13 → MAV_MISSION_OPERATION_CANCELLED)."""
    entry = mavlink.enums.get(enum, {}).get(value)
    return entry.name if entry is not None else f"{enum}({value})"


@dataclass(kw_only=True)
class Retrier:
    """A deadline and a retry count: the bookkeeping every operation repeats."""

    retries: int
    deadline: float = 0.0
    used: int = 0
    total_used: int = field(default=0)

    def arm(self, now: float, timeout: float, *, progress: bool = True) -> None:
        """Set the next deadline; progress (a fresh answer) resets the retry count."""
        self.deadline = now + timeout
        if progress:
            self.used = 0

    def expired(self, now: float) -> bool:
        return now >= self.deadline

    def spend(self, limit: int | None = None) -> bool:
        """Use one retry; False when none is left (of `limit`, default `retries`)."""
        if self.used >= (self.retries if limit is None else limit):
            return False
        self.used += 1
        self.total_used += 1
        return True
