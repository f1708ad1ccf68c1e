"""`gcs bench repair` on tiny missions: every rival on every failure kind, stability counted; bad flags refused."""

from __future__ import annotations

import argparse
import json

import pytest

from gcs.bench import repair as bench
from missions.errors import ElaiaError


def args(tmp_path, **kw) -> argparse.Namespace:
    p = argparse.ArgumentParser()
    bench.add_arguments(p)
    ns = p.parse_args(
        [
            "--sizes",
            "10",
            "--seeds",
            "1",
            "--time-limit",
            "3",
            "--plan-time-limit",
            "2",
            "--workers",
            "1",
            "--json",
            str(tmp_path / "repair.json"),
        ]
    )
    for k, v in kw.items():
        setattr(ns, k, v)
    return ns


@pytest.mark.slow
def test_bench_runs_every_rival_and_writes_json(tmp_path, capsys):
    assert bench.run(args(tmp_path)) == 0
    out = capsys.readouterr().out
    assert "| tasks | rival |" in out and "wall time" in out and "1 per (task, vehicle) changed" in out
    doc = json.loads((tmp_path / "repair.json").read_text())
    assert {(s["size"], s["rival"]) for s in doc["summary"]} == {(10, r) for r in bench.RIVALS}
    assert [c["failure"].split()[0] for c in doc["cases"]] == list(bench.FAILURES)
    for case in doc["cases"]:
        assert case["depth"] >= 1 and 0 <= case["small_share"] <= 1
        best = case["best"]
        for name, run in case["runs"].items():
            assert run["objective"] is not None, (name, run)
            assert run["objective"] >= best - 1e-9 and case["gaps"][name] >= 0
            assert run["first_s"] <= run["final_s"] + 1e-6
            assert run["uploads"] is not None and run["items"] >= run["uploads"]
            assert run["moved_tasks"] >= 0 and run["shift_s"] >= 0
        # local repair re-solves only its scope: its vehicles are the only ones that can change
        local = case["runs"]["paper"]
        assert local["uploads"] <= local["scope_vehicles"]
        assert case["runs"]["scratch"]["level"] == -1 and case["runs"]["warm"]["level"] == 0


def test_bad_flags_are_refused(tmp_path):
    with pytest.raises(ElaiaError, match="--sizes"):
        bench.run(args(tmp_path, sizes="ten"))
    with pytest.raises(ElaiaError, match="--rivals"):
        bench.run(args(tmp_path, rivals="local,oracle"))
    with pytest.raises(ElaiaError, match="--failures"):
        bench.run(args(tmp_path, failures="meteor"))
    with pytest.raises(ElaiaError, match="--widen-levels"):
        bench.run(args(tmp_path, widen_levels=-1))
    with pytest.raises(ElaiaError, match="--widen-time-limit"):
        bench.run(args(tmp_path, widen_time_limit=0.0))
