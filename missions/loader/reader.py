"""The loader's reader: problems with their key path and line, typed readers of raw YAML values, and how
values are shown in messages."""

from __future__ import annotations

import math
import reprlib
from typing import Any

from missions import safe_yaml
from missions.errors import Problem
from missions.limits import LIMITS, Limits
from missions.loader.suggest import did_you_mean, some
from missions.model import Mission

MAX_NAME = 200  # characters in a name (a task, a point, a service): names end up in messages and MAVLink text
MAX_ENTRIES = 1_000  # services, colours, consumables of a vehicle; needs of a recipe

join = safe_yaml.join


def type_name(x: Any) -> str:
    """What a raw value is, in the words of a message."""
    return {
        dict: "a mapping",
        list: "a list",
        str: "text",
        bool: "true/false",
        int: "a number",
        float: "a number",
        type(None): "nothing",
    }.get(type(x), type(x).__name__)


_REPR = reprlib.Repr()
_REPR.maxstring = _REPR.maxother = 60
_REPR.maxlist = _REPR.maxdict = 6
_REPR.maxlevel = 3


def show(x: Any) -> str:
    """A value as the file wrote it, cut short: an error message never repeats a 10 MB list."""
    return _REPR.repr(x)


def bound(x: float) -> str:
    """A bound as people write it: 604,800 and 1,000,000, 0.1, 3.4e+38."""
    return f"{int(x):,}" if float(x).is_integer() and abs(x) < 1e15 else f"{x:g}"


def cut(x: Any, most: int = 80) -> str:
    """Text cut short for a message."""
    text = str(x)
    return text if len(text) <= most else text[:most] + f"… ({len(text):,} characters)"


def looks_numeric(x: Any) -> bool:
    """Text that YAML read as text but that reads as a number."""
    if not isinstance(x, str):
        return False
    try:
        float(x.replace("_", ""))
    except ValueError:
        return False
    return True


class Reader:
    """Walks the raw data, collecting problems and warnings; the section readers (`read_*`) build model values
    where the data allows."""

    def __init__(self, lines: dict[str, int], limits: Limits = LIMITS) -> None:
        self.lines = lines
        self.limits = limits
        self.problems: list[Problem] = []
        self.warnings: list[Problem] = []
        self.partial: Mission | None = None  # the mission as far as it validated (for further checks)
        # the raw sections, read before their validation: one bad vehicle or task must not make every
        # reference to it look wrong too
        self.raw_vehicles: dict[Any, Any] = {}
        self.raw_tasks: dict[Any, Any] = {}

    def _problem(self, path: str, message: str) -> Problem:
        return Problem(path=path, message=message, line=safe_yaml.line_of(self.lines, path))

    def err(self, path: str, message: str) -> None:
        self.problems.append(self._problem(path, message))

    def warn(self, path: str, message: str) -> None:
        """Accepted, but the operator should know (the CLI prints these on stderr)."""
        self.warnings.append(self._problem(path, message))

    def mapping(self, x: Any, path: str, what: str = "a mapping") -> dict[str, Any]:
        if x is None:
            return {}
        if not isinstance(x, dict):
            self.err(path, f"expected {what}, got {type_name(x)}")
            return {}
        return x

    def sized(self, x: dict[Any, Any] | list[Any], path: str, most: int, what: str) -> bool:
        """Whether a section keeps its size limit (else one problem, and the section is not read)."""
        if len(x) > most:
            self.err(path, f"{len(x):,} {what}; a mission file has at most {most:,} (the loader's limit)")
            return False
        return True

    def keys(self, x: dict[str, Any], allowed: set[str], path: str) -> None:
        for k in x:
            if k not in allowed:
                self.err(
                    join(path, k),
                    f"unknown key '{cut(k)}'{did_you_mean(k, allowed)}; expected one of {', '.join(sorted(allowed))}",
                )

    def number(
        self,
        x: Any,
        path: str,
        *,
        minimum: float | None = None,
        integer: bool = False,
        positive: bool = False,
        maximum: float | None = None,
        unit: str = "",
    ) -> float | None:
        """A finite number within its bounds; `unit` (e.g. " s") is said with them."""
        if isinstance(x, bool) or not isinstance(x, int | float) or (isinstance(x, float) and not math.isfinite(x)):
            hint = ""
            if looks_numeric(x):  # YAML 1.1 reads 1e5 (no dot, no sign after e) as text
                hint = " (YAML reads it as text: write it with a dot and a signed exponent, e.g. 1.0e+5, or in full)"
            self.err(
                path, f"expected {'a whole number' if integer else 'a number'}, got {type_name(x)} {show(x)}{hint}"
            )
            return None
        if isinstance(x, int) and not _fits_float(x):
            self.err(path, "an integer too large to be a number (beyond 1.8e+308)")
            return None
        if integer and not float(x).is_integer():
            self.err(path, f"expected a whole number, got {x!r}")
            return None
        if positive and x <= 0:
            self.err(path, f"must be greater than 0{unit}, got {x:g}")
            return None
        if minimum is not None and x < minimum:
            self.err(path, f"must be at least {bound(minimum)}{unit}, got {x:g}")
            return None
        if maximum is not None and x > maximum:
            self.err(path, f"must be at most {bound(maximum)}{unit}, got {x:g}")
            return None
        return int(x) if integer else float(x)

    def seconds(self, x: Any, path: str) -> float | None:
        """A time in seconds: a duration, a window bound, a latency."""
        return self.number(x, path, minimum=0, maximum=self.limits.seconds, unit=" s")

    def text(self, x: Any, path: str) -> str | None:
        if not isinstance(x, str) or not x:
            self.err(path, f"expected a name, got {type_name(x)} {show(x)}")
            return None
        if len(x) > MAX_NAME:
            self.err(path, f"a name is at most {MAX_NAME} characters, got {len(x):,}")
            return None
        return x

    def name_list(self, x: Any, path: str) -> list[str]:
        if x is None:
            return []
        if isinstance(x, str):
            x = [x]
        if not isinstance(x, list):
            self.err(path, f"expected a list of names, got {type_name(x)}")
            return []
        out = []
        for i, item in enumerate(x):
            s = self.text(item, join(path, i))
            if s is not None:
                out.append(s)
        return out

    def interval(self, x: Any, path: str) -> tuple[float, float] | None:
        if isinstance(x, int | float) and not isinstance(x, bool):
            v = self.seconds(x, path)
            return None if v is None else (v, v)
        if not isinstance(x, list) or len(x) != 2:
            self.err(path, f"expected [min, max], got {type_name(x)} {show(x)}")
            return None
        lo = self.seconds(x[0], join(path, 0))
        hi = self.seconds(x[1], join(path, 1))
        if lo is None or hi is None:
            return None
        if lo > hi:
            self.err(path, f"min {lo:g} is greater than max {hi:g}")
            return None
        return (lo, hi)

    def units(self, x: Any, path: str, *, integer: bool, allow_zero: bool = False) -> dict[str, Any]:
        """Service units (whole, > 0) or amounts of consumables (>= 0), each within its limit."""
        out: dict[str, Any] = {}
        most = self.limits.units if integer else self.limits.consumable
        d = self.mapping(x, path, "a mapping of name -> amount")
        if not self.sized(d, path, MAX_ENTRIES, "entries"):
            return out
        for k, n in d.items():
            v = self.number(
                n,
                join(path, k),
                integer=integer,
                minimum=0 if allow_zero else None,
                positive=not allow_zero,
                maximum=most,
            )
            if v is not None:
                out[str(k)] = v
        return out

    def listed(self, raw: Any, path: str, noun: str, expected: str) -> list[Any]:
        """A list section within its size limit (nothing: an empty one); else a problem and nothing to read."""
        if raw is None:
            return []
        if not isinstance(raw, list):
            self.err(path, f"expected {expected}, got {type_name(raw)}")
            return []
        return raw if self.sized(raw, path, MAX_ENTRIES, noun) else []

    def point_ref(self, x: Any, path: str, points: dict[str, Any]) -> str | None:
        name = self.text(x, path)
        if name is not None and name not in points:
            self.err(path, f"unknown point '{name}'{did_you_mean(name, points.keys())}; map.points has {some(points)}")
            return None
        return name


def _fits_float(x: int) -> bool:
    """Whether an integer converts to a float (YAML reads a 401-digit literal as a Python int)."""
    try:
        float(x)
    except OverflowError:
        return False
    return True
