"""A journal whose disk fills mid-mission (issue 24, item 4): a real tmpfs, mounted in a private mount namespace
of the `gcs run` child (root only) and filled to the last byte once the mission runs, against stub vehicles
over UDP on 127.0.0.1."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import time
from pathlib import Path

import pytest

from sitl_stub.fleet import StubFleet
from tests.harness import GCS
from tests.integration.conftest import mission_on_free_port

pytestmark = [
    pytest.mark.slow,
    pytest.mark.timeout(180),
    pytest.mark.skipif(
        os.geteuid() != 0 or not (shutil.which("unshare") and shutil.which("nsenter")), reason="mounts a tmpfs: root"
    ),
]
SCALE = 20


def lines(p: Path) -> list[dict]:
    out = []
    for ln in p.read_text().splitlines() if p.exists() else []:
        try:
            out.append(json.loads(ln))
        except json.JSONDecodeError:
            break
    return out


def wait_for(p: Path, proc: subprocess.Popen, pred, bound: float = 90.0) -> dict:
    deadline = time.monotonic() + bound
    while time.monotonic() < deadline:
        hit = [r for r in lines(p) if pred(r)]
        if hit:
            return hit[0]
        if proc.poll() is not None:
            break
        time.sleep(0.05)
    hit = [r for r in lines(p) if pred(r)]
    assert hit, f"no such record (rc {proc.poll()}); last: {lines(p)[-3:]}"
    return hit[0]


def test_a_full_journal_disk_is_said_the_run_carries_on_and_sigterm_ends_it_cleanly(tmp_path):
    path, _ = mission_on_free_port(tmp_path, "paper-faults.yaml")
    disk = tmp_path / "disk"
    disk.mkdir()
    events, err = tmp_path / "events.jsonl", tmp_path / "err"
    run = [*GCS, "run", str(path), "--time-scale", str(SCALE), "--workers", "1", "--quiet"]
    run += ["--journal", str(disk / "j.sqlite"), "--events", str(events), "--max-seconds", "120"]
    # the journal's directory is a 1 MiB tmpfs in the child's own mount namespace: a disk that fills
    script = f'mount -t tmpfs -o size=1m tmpfs "{disk}" && exec "$@"'
    cmd = ["unshare", "--mount", "--propagation", "private", "sh", "-c", script, "sh", *run]
    with StubFleet.from_mission_file(path, speedup=SCALE, ready_after=0.5), open(err, "w") as e:
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=e)
        try:
            wait_for(events, proc, lambda r: r["type"] == "firing")  # mid-mission: the disk fills now
            fill = ["nsenter", "-t", str(proc.pid), "-m", "dd", "if=/dev/zero", f"of={disk}/fill", "bs=4k"]
            subprocess.run(fill, capture_output=True, timeout=30)  # ends at "No space left on device"
            stopped = wait_for(events, proc, lambda r: r["type"] == "journal_stopped")
            n = len(lines(events))
            # not frozen: the run goes on firing transitions after its journal stopped
            wait_for(events, proc, lambda r: r["type"] == "firing" and lines(events).index(r) >= n)
            proc.send_signal(signal.SIGTERM)
            rc = proc.wait(90)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait(10)
    stderr = err.read_text(errors="replace")
    records = lines(events)
    assert "full" in stopped["error"], stopped
    assert stopped["path"] == str(disk / "j.sqlite")
    assert "Traceback" not in stderr and "OperationalError" not in stderr.replace(stopped["error"], ""), stderr[-3000:]
    assert rc == 130, stderr[-3000:]
    assert [r["type"] for r in records].count("journal_stopped") == 1
    assert any(r["type"] == "safety" and r["command"] == "leave" for r in records), records[-4:]
    assert records[-1]["type"] == "finished" and records[-1]["why"] == "SIGTERM", records[-3:]
