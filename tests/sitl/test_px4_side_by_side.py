"""Two PX4 SITL processes with the same instance number, each in its own network namespace, at the same time:
what two pytest workers do when both fly PX4. PX4 locks `/tmp/px4_lock-N` host-wide and refuses a second
instance N ("PX4 server already running"); `Px4Fleet` gives each process a private `/tmp`, so both boot."""

from __future__ import annotations

import shutil
import tempfile
import threading
from pathlib import Path

import pytest
from pymavlink import mavutil

from gcs.netns import NetNamespace
from gcs.px4_sitl import GCS_URL, Px4Fleet, Px4Vehicle, find_px4

pytestmark = pytest.mark.timeout(180)


def test_two_px4_instance_zero_boot_side_by_side_and_leave_the_host_tmp_alone(px4_netns):
    before = set(Path("/tmp").glob("px4_lock-*"))
    heard: dict[int, int | None] = {}
    logs: dict[int, str] = {}
    booted = threading.Barrier(2, timeout=120)  # both are up at once before either stops

    def fly(i: int, ns: NetNamespace) -> None:
        with ns.entered(), Px4Fleet([Px4Vehicle(name="q", kind="copter", instance=0)], seconds=150) as fleet:
            link = mavutil.mavlink_connection(GCS_URL.replace("udpin://", "udpin:"))
            try:
                hb = link.recv_match(type="HEARTBEAT", blocking=True, timeout=90)
                heard[i] = hb.autopilot if hb is not None else None
                logs[i] = fleet.log_tail("q")
                booted.wait()
                alive = fleet.procs["q"].poll() is None
                heard[i] = heard[i] if alive else None
            finally:
                link.close()

    with NetNamespace() as other:
        threads = [threading.Thread(target=fly, args=(i, ns)) for i, ns in enumerate((px4_netns, other))]
        for t in threads:
            t.start()
        for t in threads:
            t.join(170)
    assert heard == {0: mavutil.mavlink.MAV_AUTOPILOT_PX4, 1: mavutil.mavlink.MAV_AUTOPILOT_PX4}, logs
    assert not any("already running" in text for text in logs.values()), logs
    assert set(Path("/tmp").glob("px4_lock-*")) == before  # the locks stayed in the private /tmp


def test_px4_boots_when_its_own_folder_is_under_tmp(px4_netns):
    """A checkout and `../shared` may both live under /tmp: the private /tmp must not hide PX4's folder."""
    home = Path(tempfile.mkdtemp(prefix="elaia-px4-home-", dir="/tmp")) / "px4-sitl"
    try:
        shutil.copytree(find_px4(), home, symlinks=True)
        with (
            px4_netns.entered(),
            Px4Fleet([Px4Vehicle(name="q", kind="copter", instance=0)], seconds=150, home=home) as fleet,
        ):
            link = mavutil.mavlink_connection(GCS_URL.replace("udpin://", "udpin:"))
            try:
                hb = link.recv_match(type="HEARTBEAT", blocking=True, timeout=90)
            finally:
                link.close()
            assert hb is not None and hb.autopilot == mavutil.mavlink.MAV_AUTOPILOT_PX4, fleet.log_tail("q")
    finally:
        shutil.rmtree(home.parent, ignore_errors=True)
