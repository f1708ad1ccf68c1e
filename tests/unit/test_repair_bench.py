"""`gcs bench repair` on tiny missions: figures for both sides, nobody outside the repair re-uploaded."""

from __future__ import annotations

import argparse
import json

import pytest

from gcs.bench import repair as bench
from missions.errors import ElaiaError


def args(tmp_path, **kw) -> argparse.Namespace:
    p = argparse.ArgumentParser()
    bench.add_arguments(p)
    ns = p.parse_args(["--sizes", "10,12", "--seeds", "2", "--time-limit", "5", "--plan-time-limit", "2",
                       "--workers", "1", "--json", str(tmp_path / "repair.json")])
    for k, v in kw.items():
        setattr(ns, k, v)
    return ns


@pytest.mark.slow
def test_bench_runs_and_writes_json(tmp_path, capsys):
    assert bench.run(args(tmp_path)) == 0
    out = capsys.readouterr().out
    assert "tasks" in out and "time ×" in out
    doc = json.loads((tmp_path / "repair.json").read_text())
    assert [s["size"] for s in doc["summary"]] == [10, 12]
    for row in doc["results"]:
        assert row["local_objective"] is not None, row
        assert row["outside_uploads"] == 0
        assert row["local_uploads"] is not None and row["local_uploads"] <= row["scope_vehicles"]
        assert row["widened"] >= row["widen_adopted"] and row["widen_s"] <= row["local_s"] + 1e-6


def test_bad_sizes_are_refused(tmp_path):
    with pytest.raises(ElaiaError, match="--sizes"):
        bench.run(args(tmp_path, sizes="ten"))


def test_bad_widening_flags_are_refused(tmp_path):
    with pytest.raises(ElaiaError, match="--widen-levels"):
        bench.run(args(tmp_path, widen_levels=-1))
    with pytest.raises(ElaiaError, match="--widen-time-limit"):
        bench.run(args(tmp_path, widen_time_limit=0.0))
