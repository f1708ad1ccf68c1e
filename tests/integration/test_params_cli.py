"""`gcs param get|set|diff` against stub vehicles over real UDP, and the pre-flight failsafe check of `gcs upload`
and `gcs run`: one line / record per vehicle saying what it does if this GCS is lost."""

from __future__ import annotations

import json

import pytest

from sitl_stub.fleet import StubFleet
from tests.harness import GcsRun, gcs
from tests.integration.conftest import mission_on_free_port

pytestmark = pytest.mark.slow


def test_param_get_set_and_diff_against_a_saved_file(tmp_path):
    path, _ = mission_on_free_port(tmp_path)
    saved = tmp_path / "a.param"
    saved.write_text("# saved by MAVProxy\nRTL_ALT 1500\nWPNAV_SPEED,650\nFS_GCS_ENABLE 1\n")
    with StubFleet.from_mission_file(path, speedup=10).run_in_thread() as fleet:
        got = gcs("param", "get", str(path), "b", "RTL_ALT")
        changed = gcs("param", "set", str(path), "b", "WPNAV_SPEED", "650", "--json")
        cruise = fleet.vehicles[2].parts.body.cruise  # read after the set's PARAM_VALUE: the stub's loop is idle on it
        diff = gcs("param", "diff", str(path), "b", str(saved))
        missing = gcs("param", "get", str(path), "b", "FS_GCS_ENABLE")
        kept = gcs("param", "set", str(path), "b", "RTL_ALT", "2000")
    assert got.returncode == 0 and got.stdout == "RTL_ALT 1500\n", got.stderr
    assert changed.returncode == 0, changed.stderr
    assert json.loads(changed.stdout)["value"] == 650 and json.loads(changed.stdout)["was"] != 650
    assert cruise == pytest.approx(6.5)
    # the vehicle now has WPNAV_SPEED 650 and RTL_ALT 1500 as the file says; FS_GCS_ENABLE it has not
    assert diff.returncode == 1, diff.stderr
    assert diff.stdout.splitlines()[0].split() == [
        "FS_GCS_ENABLE",
        "vehicle",
        "(not",
        "on",
        "the",
        "vehicle)",
        "file",
        "1",
    ]
    assert "1 of 3 parameters in" in diff.stdout and "(2 the same)" in diff.stdout
    assert missing.returncode == 1 and "vehicle 2 has no parameter FS_GCS_ENABLE" in missing.stderr
    assert kept.returncode == 1 and "vehicle 2 kept RTL_ALT = 1500 (asked 2000)" in kept.stderr


def test_param_usage_errors_exit_2_with_the_argument_named(tmp_path):
    path, _ = mission_on_free_port(tmp_path)
    bad = tmp_path / "bad.param"
    bad.write_text("RTL_ALT 1500 2\n")
    for args, words in (
        (("get", str(path), "a"), "param get: expected NAME after VEHICLE"),
        (("set", str(path), "a", "RTL_ALT", "high"), "VALUE: not a number: 'high'"),
        (("get", str(path), "zz", "RTL_ALT"), "VEHICLE: no vehicle 'zz'"),
        (("diff", str(path), "a", str(bad)), "bad.param:1: expected NAME VALUE or NAME,VALUE"),
        (("get", str(path), "a", "RTL ALT"), "NAME: not a parameter name"),
    ):
        r = gcs("param", *args)
        assert r.returncode == 2 and words in r.stderr, (args, r.stderr)
        assert "Traceback" not in r.stderr


def test_upload_and_run_say_what_each_vehicle_does_if_this_gcs_is_lost(tmp_path):
    path, _ = mission_on_free_port(tmp_path)
    with StubFleet.from_mission_file(path, speedup=20).run_in_thread():
        up = gcs("upload", str(path), "--workers", "1", "--quiet")
        run = GcsRun(path, tmp_path)
        try:
            records = [
                run.wait_for(lambda r, v=v: r.get("type") == "failsafe" and r.get("vehicle") == v) for v in "abcd"
            ]
            started = run.wait_for(lambda r: r.get("type") == "started")
        finally:
            run.kill()
    assert up.returncode == 0, up.stderr
    lines = [ln for ln in up.stdout.splitlines() if "GCS loss" in ln]
    # the stub keeps no failsafe parameters (sitl_stub/params.py): unknown, and said as a warning
    assert [ln.split(":")[1].strip() for ln in lines] == ["a", "b", "c", "d"]
    assert all(ln.startswith("warning: ") and "GCS loss → unknown (no FS_GCS_ENABLE on board)" in ln for ln in lines)
    assert "RTL at 15 m" in lines[0]
    lines_of = {r["vehicle"]: r for r in records}
    assert lines_of["a"]["warning"] is True and lines_of["a"]["params"]["RTL_ALT"] == 1500
    assert lines_of["a"]["line"].startswith("a: GCS loss → unknown")
    assert all(r["time"] <= started["time"] for r in records)  # checked before start
