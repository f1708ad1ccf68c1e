"""Benchmark instances as Missions: PSPLIB multi-mode, MSPSP, and seeded generated missions.

Every instance becomes an ordinary `Mission`, so the benchmarks measure the same `plan()` an
operator uses. The data files are read in place (never copied into the repo).
"""

from __future__ import annotations

from pathlib import Path

from missions.errors import ElaiaError


class BenchmarkDataError(ElaiaError):
    """A benchmark file that could not be read or does not have the expected format."""

    title = "bad benchmark data"


def read_instance(path: str | Path) -> tuple[str, str]:
    """An instance file's name (its stem) and text; BenchmarkDataError when it cannot be read."""
    p = Path(path)
    try:
        return p.stem, p.read_text(encoding="ascii", errors="replace")
    except OSError as e:
        raise BenchmarkDataError(f"{p}: {e.strerror}") from None
