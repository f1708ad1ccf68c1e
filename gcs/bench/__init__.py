"""Benchmarks behind `gcs bench NAME`: each module `gcs.bench.<name>` exposes `add_arguments(parser)` and `run(args) -> int`."""

from __future__ import annotations

import os
from pathlib import Path

from missions.benchmarks import BenchmarkDataError

DATA_ENV = "ELAIA_BENCH_DATA"


def data_dir(explicit: str | None) -> Path:
    """The benchmark data folder: `--data`, else $ELAIA_BENCH_DATA, else ../shared/bench beside the repo."""
    if explicit:
        where = Path(explicit)
    elif os.environ.get(DATA_ENV):
        where = Path(os.environ[DATA_ENV])
    else:
        where = Path(__file__).resolve().parents[2].parent / "shared" / "bench"
    if not where.is_dir():
        raise BenchmarkDataError(f"benchmark data folder {where} not found; give --data DIR or set {DATA_ENV}")
    return where
