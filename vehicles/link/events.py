"""What a `Link` tells its subscribers and its callers: the messages it hears, the progress and outcome of its
operations, and the typed errors a failed operation raises."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from vehicles.link.errors import BadReadBack, CommandRejected, MissionRejected, TransferTimeout
from vehicles.link.protocol import Done, Failed, Progress


@dataclass(frozen=True, kw_only=True)
class Received:
    """A message from a vehicle, as the link's subscribers see it."""

    sysid: int
    compid: int
    msg: Any
    time: float


@dataclass(frozen=True, kw_only=True)
class OperationEvent:
    """Progress or the outcome of an operation on one vehicle."""

    sysid: int
    event: Progress | Done | Failed


def _raise_for(failure: Failed, sysid: int) -> None:
    kw: dict[str, Any] = {"origin": failure.op, "sysid": sysid, "result": failure.result}
    if failure.kind == "timeout":
        raise TransferTimeout(failure.message, **kw)
    if failure.kind == "invalid":
        raise BadReadBack(failure.message, **kw)
    if failure.op in ("upload", "download", "clear"):
        raise MissionRejected(failure.message, **kw)
    raise CommandRejected(failure.message, reason=failure.reason, **kw)
