"""What the operator reviewed is what flies: `gcs upload --plan` against stub vehicles over real UDP sends
exactly the items `gcs upload --plan --dry-run` prints, every time; `gcs run --plan` flies that plan."""

from __future__ import annotations

import json
import subprocess
from dataclasses import replace
from pathlib import Path

import pytest
from pymavlink import mavutil

from gcs.itemtable import format_items
from sitl_stub.fleet import StubFleet
from tests import harness
from tests.integration.conftest import mission_on_free_port
from vehicles.items import MissionItem

pytestmark = pytest.mark.slow


def gcs(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    r = harness.gcs(*args, timeout=timeout)
    assert "Traceback" not in r.stderr, r.stderr
    return r


def tables(dry_run: str) -> dict[int, str]:
    """sysid -> the item table the dry run printed for that vehicle."""
    out: dict[int, str] = {}
    for block in dry_run.strip().split("\n\n"):
        head, _, table = block.partition("\n")
        assert head.startswith("# "), head
        out[int(head.split("sysid ")[1].split(",")[0])] = table
    return out


def _fields(m) -> tuple:
    return (
        m.get_type(),
        m.seq,
        m.frame,
        m.command,
        m.autocontinue,
        m.x,
        m.y,
        m.z,
        *(str(getattr(m, f"param{i}")) for i in range(1, 5)),
    )


def sent_items(tlog_dir: Path) -> dict[int, list]:
    """sysid -> the mission items the GCS put on the wire to it (the last copy of each seq), from its .tlog."""
    by: dict[int, dict[int, list]] = {}
    for f in tlog_dir.glob("*.tlog"):
        log = mavutil.mavlink_connection(str(f), dialect="ardupilotmega")
        while (m := log.recv_match(type=["MISSION_ITEM_INT", "MISSION_ITEM"])) is not None:
            if m.get_srcSystem() == 255:
                by.setdefault(m.target_system, {}).setdefault(m.seq, []).append(m)
    out = {}
    for sysid, seqs in by.items():
        for copies in seqs.values():  # a re-sent item is the same item
            assert len({_fields(c) for c in copies}) == 1, copies
        out[sysid] = [seqs[s][-1] for s in sorted(seqs)]
    return out


def as_printed(table: str, wire: list) -> str:
    """The wire items in the dry run's table: every column from the wire, but `serves` (the plan place an
    item serves, never sent) from the table, and a param the table shows unset (-) is unset if the wire
    carries NaN or, as ArduPilot's firmware wants (docs/operations.md, "Uploading to a fleet"), 0."""
    lines = table.splitlines()
    header = lines[0]
    params_at, lat_at, serves_at = header.index("params"), header.index("lat"), header.index("serves")
    items = []
    for row, msg in zip(lines[1:], wire, strict=True):
        it = MissionItem.from_wire(msg)
        shown = row[params_at:lat_at].split("|")[0].split()
        unset = [i for i, p in enumerate(shown) if p == "-"]
        for i in unset:
            value = getattr(it, f"param{i + 1}")
            assert value in (None, 0.0), (row, value)
            it = replace(it, **{f"param{i + 1}": None})
        items.append(replace(it, ref=row[serves_at:].strip() or None))
    return format_items(items)


def test_the_upload_of_a_saved_plan_sends_exactly_what_its_dry_run_prints_every_time(tmp_path):
    path, _ = mission_on_free_port(tmp_path)
    saved = tmp_path / "p.json"
    assert gcs("plan", str(path), "--out", str(saved), "--quiet").returncode == 0
    dry = [gcs("upload", str(path), "--plan", str(saved), "--dry-run") for _ in range(3)]
    assert all(r.returncode == 0 for r in dry)
    assert dry[0].stdout == dry[1].stdout == dry[2].stdout
    printed = tables(dry[0].stdout)
    assert sorted(printed) == [1, 2, 3, 4]
    with StubFleet.from_mission_file(path, speedup=10).run_in_thread() as fleet:
        for k in range(3):
            tlog = tmp_path / f"tlog-{k}"
            tlog.mkdir()
            r = gcs("upload", str(path), "--plan", str(saved), "--tlog", str(tlog))
            assert r.returncode == 0, r.stdout + r.stderr
            wire = sent_items(tlog)
            assert sorted(wire) == [1, 2, 3, 4]
            for sysid, table in printed.items():
                assert as_printed(table, wire[sysid]) == table, f"upload {k}, sysid {sysid}"
                assert len(fleet.state(sysid).mission) == len(table.splitlines()) - 1


def test_gcs_run_flies_the_saved_plan(tmp_path):
    path, _ = mission_on_free_port(tmp_path, "paper-faults.yaml")
    saved = tmp_path / "p.json"
    assert gcs("plan", str(path), "--out", str(saved), "--quiet").returncode == 0
    plan = json.loads(saved.read_text())
    with StubFleet.from_mission_file(path, speedup=harness.GcsRun.time_scale, ready_after=0.5).run_in_thread():
        run = harness.GcsRun(path, tmp_path, "--plan", str(saved), journal=tmp_path / "j.sqlite", tlog=False)
        rc = run.finish(timeout=100)
    err = run.stderr()
    assert rc == 0 and "Traceback" not in err, err[-2000:]
    lines = run.lines()
    first = next(ln for ln in lines if ln["type"] == "plan")
    assert first["version"] == 1 and first["objective"] == plan["objective"]
    assert first["tasks"] == {
        t["task"]: {"recipe": t["recipe"], "start": t["start"], "end": t["end"], "agents": sorted(t["agents"])}
        for t in plan["tasks"]
    }
    assert [ln["status"] for ln in lines if ln["type"] == "finished"] == ["complete"]


def test_upload_json_reports_each_vehicle_and_its_dry_run_the_items(tmp_path):
    path, _ = mission_on_free_port(tmp_path)
    saved = tmp_path / "p.json"
    assert gcs("plan", str(path), "--out", str(saved), "--quiet").returncode == 0
    dry = gcs("upload", str(path), "--plan", str(saved), "--dry-run", "--json")
    planned = {v["sysid"]: v["items"] for v in json.loads(dry.stdout)}
    assert sorted(planned) == [1, 2, 3, 4] and all(items[0]["serves"] == "home" for items in planned.values())
    with StubFleet.from_mission_file(path, speedup=10).run_in_thread() as fleet:
        r = gcs("upload", str(path), "--plan", str(saved), "--json", "--vehicle", "a", "--vehicle", "c")
        assert r.returncode == 0, r.stderr
        results = json.loads(r.stdout)  # nothing but the JSON on stdout: no progress bars
        assert [(x["vehicle"], x["ok"], x["verified"], x["error"]) for x in results] == [
            ("a", True, True, None),
            ("c", True, True, None),
        ]
        for x in results:
            assert x["items"] == len(planned[x["sysid"]]) == len(fleet.state(x["sysid"]).mission)


def test_link_on_the_command_line_reaches_a_fleet_the_file_does_not_name(tmp_path):
    # the stubs listen for the GCS on the file's port; the file given to gcs names another one
    path, port = mission_on_free_port(tmp_path)
    elsewhere = tmp_path / "elsewhere.yaml"
    elsewhere.write_text(path.read_text().replace(f"127.0.0.1:{port}", "127.0.0.1:9"), encoding="utf-8")
    bad = gcs("upload", str(elsewhere), "--dry-run", "--link", "a=udpin://127.0.0.1:0", "--link", "zz=tcp://h:1")
    assert bad.returncode == 2
    assert "--link a: the port must be within 1..65535" in bad.stderr and "no vehicle 'zz'" in bad.stderr
    with StubFleet.from_mission_file(path, speedup=10).run_in_thread():
        r = gcs("upload", str(elsewhere), "--json", "--wait", "20", "--link", f"all=udpin://127.0.0.1:{port}")
        assert r.returncode == 0, r.stderr
        assert [(x["vehicle"], x["link"], x["ok"]) for x in json.loads(r.stdout)] == [
            (v, f"udpin://127.0.0.1:{port}", True) for v in "abcd"
        ]
