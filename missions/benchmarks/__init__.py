"""Benchmark instances as Missions: PSPLIB multi-mode, MSPSP, and seeded generated missions.

Every instance becomes an ordinary `Mission`, so the benchmarks measure the same `plan()` an
operator uses. The data files are read in place (never copied into the repo).
"""

from __future__ import annotations

from missions.errors import ElaiaError


class BenchmarkDataError(ElaiaError):
    """A benchmark file that could not be read or does not have the expected format."""

    title = "bad benchmark data"
