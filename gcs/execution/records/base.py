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

# every record class by KIND, filled as each class is defined (`Record.__init_subclass__`); where a kind has
# several shapes, a subclass comes before the class it refines (its shape is the more specific)
KINDS: dict[str, tuple[type[Record], ...]] = {}


def key(name: str, default: Any = MISSING, *, omit: bool = False) -> Any:
    """A field whose JSON key is not a Python name (`class`) or is taken (`kind` is the record's own);
    `omit`: left out while None, as `opt()`."""
    return field(default=default, metadata={"key": name, "omit": omit})


@dataclass(frozen=True, kw_only=True)
class Record:
    """A line for the journal, stdout and --events: its KIND and JSON-ready fields."""

    KIND: ClassVar[str] = ""
    time: float

    def __init_subclass__(cls, kind: str | None = None, register: bool = True, **kw: Any) -> None:
        """`class Started(Record, kind="started")`: the class is the record of that kind (a subclass without
        `kind` refines its base's); `register=False` for a base of several kinds' shapes or a reader's own."""
        super().__init_subclass__(**kw)
        if kind is not None:
            cls.KIND = kind
        if not register:
            return
        known = KINDS.get(cls.KIND, ())
        at = next((i for i, c in enumerate(known) if issubclass(cls, c)), len(known))
        KINDS[cls.KIND] = (*known[:at], cls, *known[at:])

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
