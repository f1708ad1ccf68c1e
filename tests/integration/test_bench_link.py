"""`gcs bench link` end to end on a small scale: every figure is measured and every upload verifies."""

from __future__ import annotations

import json

import pytest

from tests.harness import gcs

pytestmark = pytest.mark.slow


def test_bench_link_small_run_measures_everything(tmp_path):
    out = tmp_path / "link.json"
    r = gcs(
        "bench",
        "link",
        "--items",
        "20",
        "--vehicles",
        "3",
        "--repeats",
        "2",
        "--loss",
        "0.2",
        "--json",
        str(out),
        timeout=240,
    )
    assert r.returncode == 0, r.stdout + r.stderr[-2000:]
    fig = json.loads(out.read_text())
    assert len(fig["one_100_s"]) == 2 and all(t > 0 for t in fig["one_100_s"])
    assert len(fig["mavsdk_100_s"]) == 2, fig["notes"]
    assert fig["rounds"] == 2 and len(fig["round_ratios"]) == 2  # one upload a side in each of 2 fresh stubs
    assert fig["fleet_50_verified"] == 3 and fig["lossy_fleet_50_verified"] == 3 and fig["lossy_one_verified"]
    assert "ours/mavsdk" in r.stdout
