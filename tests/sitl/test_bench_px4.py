"""`gcs bench link --px4` for real, on a small scale: it re-runs itself in a private network namespace, and
both clients' 100-item uploads to PX4 SITL are timed and read back by our link."""

from __future__ import annotations

import json

import pytest

from gcs.px4_sitl import px4_unavailable
from tests.harness import gcs

_WHY_NOT = px4_unavailable()


def test_bench_link_px4_small_run(tmp_path):
    if _WHY_NOT:
        pytest.skip(f"PX4 SITL unavailable: {_WHY_NOT}")
    out = tmp_path / "px4.json"
    r = gcs("bench", "link", "--px4", "--rounds", "2", "--repeats", "2", "--json", str(out), timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr[-2000:]
    fig = json.loads(out.read_text())
    assert fig["all_verified"] and not fig["errors"] and fig["items"] == 100
    for client in ("ours", "mavsdk"):
        assert len(fig["seconds"][client]) == 2 and all(t > 0 for t in fig["seconds"][client])
        assert fig["verified"][client] == 2
    assert "ours / mavsdk (median)" in r.stdout
