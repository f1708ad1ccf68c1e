"""`gcs demo --px4 --headless` as a user runs it: a PX4 SITL quad and an ArduRover SITL, each uploaded and
verified, fly the mixed mission to the end with nothing going wrong on the way."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from gcs.px4_sitl import px4_unavailable
from gcs.sitl import sitl_unavailable

pytestmark = pytest.mark.timeout(300)


def test_the_px4_demo_flies_the_mixed_mission_to_the_end(tmp_path):
    why = px4_unavailable() or sitl_unavailable()
    if why:
        pytest.skip(f"PX4 or ArduPilot SITL unavailable: {why}")
    # the command puts itself in a private network namespace and starts both firmwares
    r = subprocess.run(
        [sys.executable, "-m", "gcs.cli", "demo", "--px4", "--headless", "--max-seconds", "200"],
        capture_output=True,
        text=True,
        timeout=280,
        cwd=tmp_path,
    )
    assert r.returncode == 0, r.stderr[-3000:]
    lines = [json.loads(ln) for ln in r.stdout.splitlines() if ln.startswith("{")]
    uploads = {u["vehicle"]: u for u in lines if u["type"] == "upload"}
    assert set(uploads) == {"q", "c"} and all(u["ok"] for u in uploads.values())
    finished = next(e for e in lines if e["type"] == "finished")
    assert finished["status"] == "complete", finished
    assert {"photo", "meet"} <= set(finished["done"])
    assert not [e for e in lines if e["type"] == "event" and e.get("id")]  # nothing went wrong on the way
