"""What the plan checks share: their tolerances and how they write numbers and names."""

from __future__ import annotations

import difflib
from collections.abc import Iterable

EPS = 1e-6  # the file's bounds hold exactly (up to float arithmetic)


TRAVEL_EPS = 1e-3  # a travel leg's end is carried to the millisecond


def near(name: str, names: Iterable[str]) -> str:
    """ " (did you mean 'x'?)" for the closest name, else nothing."""
    close = difflib.get_close_matches(name, list(names), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def num(x: float) -> str:
    """A number as the file writes it, to the millisecond."""
    return f"{x:g}" if abs(x - round(x, 3)) < 1e-9 else f"{x:.3f}"


def span(b: tuple[float, float]) -> str:
    """A [min, max] range."""
    return f"[{num(b[0])}, {num(b[1])}]"
