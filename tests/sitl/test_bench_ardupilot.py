"""`gcs bench link --ardupilot` for real, on a small scale: it re-runs itself in a private network
namespace, every client's upload verifies, and `gcs run` brings both vehicles to AUTO and armed."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from gcs.bench.ardupilot import ORDERS
from gcs.bench.sitl_bench import EXIT_UNAVAILABLE
from gcs.sitl import sitl_unavailable
from tests.harness import gcs

_WHY_NOT = sitl_unavailable()


def test_bench_link_ardupilot_small_run(tmp_path):
    if _WHY_NOT:
        pytest.skip(f"ArduPilot SITL unavailable: {_WHY_NOT}")
    out = tmp_path / "ardupilot.json"
    r = gcs(
        "bench",
        "link",
        "--ardupilot",
        "--speedup",
        "10",
        "--rounds",
        "3",
        "--repeats",
        "3",
        "--start-scenarios",
        "cold",
        "--json",
        str(out),
        timeout=90,
    )
    assert r.returncode == 0, r.stdout + r.stderr[-2000:]
    fig = json.loads(out.read_text())
    assert fig["all_started"], fig["notes"]
    assert [rnd["order"] for rnd in fig["round_details"]] == [list(o) for o in ORDERS[:3]]
    assert fig["verified"]["ours"] == "3/3", fig["notes"]
    for client in ("ours", "mavsdk", "pymavlink"):
        # a peer client may fail a round on a loaded machine (mavsdk's 0.5 s item timeout): that is a figure of
        # the run, said with its error, and SITL is brought back for the next client (ArduPilot otherwise
        # refuses everyone until the failed transfer times out)
        ok = [rnd for rnd in fig["round_details"] if rnd["verified"][client]]
        failed = [rnd for rnd in fig["round_details"] if not rnd["verified"][client]]
        assert ok and all(client in rnd["errors"] for rnd in failed), fig["round_details"]
        assert len(fig["notes"]) >= len(failed)
        assert len(fig["seconds"][client]) == len(ok) and all(t > 0 for t in fig["seconds"][client])
        assert fig["spread"][client]["min"] <= fig["spread"][client]["median"] <= fig["spread"][client]["max"]
    assert fig["ratio_vs_mavsdk"] > 0 and fig["ratio_vs_pymavlink"] > 0
    (start,) = fig["start"]
    assert start["scenario"] == "cold" and start["error"] is None
    for v in start["vehicles"]:
        at = v["at"]
        assert at["upload_done"] is not None and at["verify_done"] is not None
        assert at["armed"] is not None and at["auto_armed"] is not None and at["started"] is not None
        assert at["heartbeat"] <= at["upload_start"] <= at["armed"] <= at["auto_armed"] <= start["all_auto_armed_s"]
    assert "ours/mavsdk" in r.stdout and "ours/pymavlink" in r.stdout


def test_bench_link_ardupilot_says_why_it_cannot_run(tmp_path):
    # no `unshare` on PATH: no private network namespace, so no SITL
    env = {**os.environ, "PATH": str(Path(sys.executable).parent)}
    env.pop("ELAIA_IN_PRIVATE_NETNS", None)
    r = subprocess.run(
        [sys.executable, "-m", "gcs.cli", "bench", "link", "--ardupilot"],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == EXIT_UNAVAILABLE, r.stdout + r.stderr
    assert "ArduPilot SITL is unavailable here" in r.stderr and "Traceback" not in r.stderr
