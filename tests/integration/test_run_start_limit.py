"""`--max-seconds` holds from the start of `gcs run` (issue 24, item 4): vehicles that never get a position
estimate keep the start sequence waiting, and the limit ends it (10 s had run 61.4 s)."""

from __future__ import annotations

import time

import pytest

from sitl_stub.fleet import StubFleet
from tests.harness import GcsRun
from tests.integration.conftest import mission_on_free_port

pytestmark = [pytest.mark.slow, pytest.mark.timeout(150)]
SCALE = 20


class Run(GcsRun):
    time_scale = SCALE
    max_seconds = 10


def test_max_seconds_ends_a_start_sequence_that_waits_and_says_why(tmp_path):
    path, _ = mission_on_free_port(tmp_path, "paper-faults.yaml")
    # no position estimate for 3,000 simulated s (150 wall s at 20x): the start waits on it
    with StubFleet.from_mission_file(path, speedup=SCALE, ready_after=3000):
        began = time.monotonic()
        run = Run(path, tmp_path)
        rc = run.finish(timeout=120)
        took = time.monotonic() - began
        lines, err = run.lines(), run.stderr()
    assert "Traceback" not in err, err[-3000:]
    assert took < 10 + 30, took  # the limit, then making the fleet safe (bounded by its own time-outs)
    assert any(r["type"] == "time_limit" and r["seconds"] == 10 for r in lines), lines[-4:]
    assert not any(r["type"] == "firing" for r in lines)
    assert lines[-1]["type"] == "finished" and lines[-1]["status"] == "aborted", lines[-3:]
    assert "--max-seconds 10 reached during the start sequence" in lines[-1]["why"]
    assert rc == 1, err[-2000:]
