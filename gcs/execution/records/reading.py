"""Reading a record back from its JSON line: by type, and by shape where a kind has several."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from gcs.execution.records.base import KINDS, Record


@dataclass(frozen=True, kw_only=True)
class OtherRecord(Record, register=False):
    """A line of a type this version does not know (a newer journal): kept as it was."""

    type: str
    fields_: dict[str, Any] = field(default_factory=dict)

    @property
    def kind(self) -> str:
        return self.type

    @property
    def data(self) -> dict[str, Any]:
        return dict(self.fields_)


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
