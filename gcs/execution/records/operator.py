"""Records of the operator's commands and of what was done to make vehicles safe."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

from gcs.execution.records.base import OMIT, Record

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
