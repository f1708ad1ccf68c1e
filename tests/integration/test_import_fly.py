"""A mission written by QGroundControl (`data/qgc_field.plan`, QGC's .plan format: take-off, three waypoints, one
of them held 10 s, a camera DO command, return to launch) imported with `gcs import`, planned with `gcs plan` and
flown with `gcs run` against a stub copter over real UDP on 127.0.0.1, to `mission complete`."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from sitl_stub.fleet import StubFleet
from tests.harness import GcsRun, free_port, gcs

pytestmark = pytest.mark.slow
PLAN = Path(__file__).parent / "data" / "qgc_field.plan"


def test_a_qgc_plan_imported_is_planned_and_flown_to_mission_complete(tmp_path):
    port = free_port()
    mission = tmp_path / "field.yaml"
    imported = gcs("import", str(PLAN), "--vehicle", "a", "--link", f"udpin:127.0.0.1:{port}", "--out", str(mission))
    assert imported.returncode == 0, imported.stderr
    assert "mission.items[3]: DO_DIGICAM_CONTROL not carried over" in imported.stderr
    planned = gcs("plan", str(mission), "--json", "--workers", "1")
    assert planned.returncode == 0, planned.stderr
    plan = json.loads(planned.stdout)
    # the three waypoints, in the file's order, the second held 10 s (its param1)
    tasks = sorted(plan["tasks"], key=lambda t: t["start"])
    assert [t["task"] for t in tasks] == ["item2", "item3", "item5"]
    assert tasks[1]["end"] - tasks[1]["start"] == 10
    source = json.loads(PLAN.read_text())["mission"]
    with StubFleet.from_mission_file(mission, speedup=GcsRun.time_scale).run_in_thread() as fleet:
        run = GcsRun(mission, tmp_path)
        try:
            done = run.wait_for(lambda r: r.get("type") == "finished", timeout=90)
            code = run.finish()
        finally:
            if run.proc.poll() is None:
                run.kill()
        reached = fleet.state(1).reached
        stored = fleet.state(1).mission
    assert code == 0, run.stderr()
    assert done["status"] == "complete" and sorted(done["done"]) == ["item2", "item3", "item5"]
    assert "mission complete" in run.stderr()
    # the copter reached each of the QGC file's waypoints: an item it stored within 1 cm (1e-7 degrees ~ 1.1 cm)
    flown = [(it.x, it.y) for it in stored if it.seq in reached and it.command == 16]
    for lat, lon in (it["params"][4:6] for it in source["items"] if it["command"] == 16):
        assert any(abs(x - lat * 1e7) <= 1 and abs(y - lon * 1e7) <= 1 for x, y in flown), (lat, lon, flown)
