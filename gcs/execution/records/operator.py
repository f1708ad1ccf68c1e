"""Records of the operator's commands and of what was done to make vehicles safe."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from gcs.execution.records.base import OMIT, Record

# -- the operator and safety ------------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class Paused(Record, kind="pause"):
    vehicles: list[str]
    skipped: dict[str, str] | None = field(default=None, metadata=OMIT)


@dataclass(frozen=True, kw_only=True)
class Continued(Record, kind="resume"):
    vehicles: list[str]


@dataclass(frozen=True, kw_only=True)
class OperatorCommand(Record, kind="operator"):
    """The operator's hold / RTL / land / disarm while the mission runs (`modes`: the mode each is put in)."""

    command: str
    vehicles: list[str]
    modes: dict[str, str]


@dataclass(frozen=True, kw_only=True)
class GuidedGoto(Record, kind="goto"):
    """The operator's go-to for one vehicle (gcs.execution.guided): where (alt metres above home), how it
    was sent, and whether the vehicle took it."""

    vehicle: str
    lat: float
    lon: float
    alt: float
    how: str
    ok: bool
    error: str | None = field(default=None, metadata=OMIT)


@dataclass(frozen=True, kw_only=True)
class Aborted(Record, kind="abort"):
    vehicles: list[str]
    mode: str | None


@dataclass(frozen=True, kw_only=True)
class SafetyDone(Record, kind="safety"):
    """What was done to make vehicles safe (gcs.safety.SafetyReport.to_json)."""

    command: str
    why: str
    ok: bool
    vehicles: list[dict[str, Any]]


@dataclass(frozen=True, kw_only=True)
class Disarmed(Record, kind="disarmed"):
    vehicle: str
    why: str
