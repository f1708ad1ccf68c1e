"""Time-outs in one clock, end to end: `gcs run --time-scale 20` against stub vehicles, a copter's link lost
while it holds at a synchronisation with its partners.

The heartbeat time-out is mission seconds, never under one wall second (docs/operations.md, "One clock"):
the first test asks for 100 mission seconds (5 wall seconds at 20×), long enough for the plan to reach the
synchronisation. The GCS must not fire it, nor send the silent copter anything, before or after it declares
the copter lost (issue 11). The second: the default 5 mission seconds is floored at 1 wall second, 20
mission seconds at 20× (issue 22: it was 5 wall seconds, 100 mission seconds).
"""

from __future__ import annotations

import time

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_stub import faults as F
from tests.integration.conftest import mission_on_free_port
from tests.integration.test_run_cases import SCALE, SYSID, Gcs, firing_started, stub

pytestmark = [pytest.mark.slow, pytest.mark.timeout(150)]
HOLD = mavlink.MAV_CMD_NAV_LOITER_UNLIM


def set_currents_to(tlog_dir, sysid: int, after_wall: float) -> list:
    """The GCS's set-current requests to a vehicle after a wall-clock time, from its .tlog."""
    out = []
    for f in tlog_dir.glob("*.tlog"):
        log = mavutil.mavlink_connection(str(f), dialect="ardupilotmega")
        while (m := log.recv_match(type=["COMMAND_LONG", "COMMAND_INT", "MISSION_SET_CURRENT"])) is not None:
            if m.get_srcSystem() != 255 or m.target_system != sysid or m._timestamp <= after_wall:
                continue
            if m.get_type() == "MISSION_SET_CURRENT" or m.command == mavlink.MAV_CMD_DO_SET_MISSION_CURRENT:
                out.append(m)
    return out


def test_a_silent_copter_gets_no_transition_and_is_lost_after_a_hundred_mission_seconds(tmp_path):
    path, _ = mission_on_free_port(tmp_path, "paper-faults.yaml")
    with stub(path) as fleet:
        gcs = Gcs(path, tmp_path, "--heartbeat-timeout", "100")  # 5 wall seconds at 20x
        first = gcs.wait_for(lambda r: r["type"] == "plan" and r["version"] == 1)
        assert first["tasks"]["stereo"]["agents"] == ["a", "b"]

        def b_holds_at_the_ridge(f) -> bool:
            s = f.state(SYSID["b"])
            holds = [it.seq for it in s.mission if it.command == HOLD]
            return len(holds) > 1 and s.current_seq == holds[1]  # its second hold: the stereo start

        deadline = time.monotonic() + 40
        while not b_holds_at_the_ridge(fleet):
            assert time.monotonic() < deadline, "b never reached the ridge"
            time.sleep(0.02)
        trigger = gcs.wait_for(firing_started("align"))  # b has waited there for a while
        assert not [r for r in gcs.of("firing") if "stereo" in r["started"]], "too late to cut b's link"
        cut = time.time()
        fleet.inject(SYSID["b"], F.LinkLoss(duration=10_000))
        lost = gcs.wait_for(lambda r: r["type"] == "event" and r.get("kind") == "vehicle_lost", timeout=60)
        new = gcs.wait_for(lambda r: r["type"] == "plan" and r["version"] == 2, timeout=60)
        assert gcs.finish(timeout=90) == 0, gcs.stderr()
    assert lost["vehicle"] == "b" and "wall clock" in lost["detail"]
    # 100 mission seconds of silence are 5 wall seconds at 20× (the trigger is the last moment b was heard)
    assert lost["time"] - trigger["time"] >= 5 * SCALE - 5, (trigger, lost)
    assert first["tasks"]["stereo"]["start"] < lost["time"], "the plan reached the stereo start meanwhile"
    with_b = [r for r in gcs.of("firing") if r["time"] > trigger["time"] and "b" in r["vehicles"]]
    assert not with_b, f"fired with the silent copter: {with_b}"
    assert not set_currents_to(gcs.tlog, SYSID["b"], cut), "set-current sent to the silent copter"
    assert "b" not in new["tasks"]["stereo"]["agents"] and "b" not in new["tasks"]["rendezvous"]["agents"]
    assert gcs.of("finished")[-1]["status"] == "complete"


def test_at_twenty_times_the_default_time_out_loses_a_link_in_twenty_mission_seconds(tmp_path):
    path, _ = mission_on_free_port(tmp_path, "paper-faults.yaml")
    with stub(path) as fleet:
        gcs = Gcs(path, tmp_path)  # the default --heartbeat-timeout: 5 mission seconds, floored at 1 wall s
        gcs.wait_for(firing_started("align"))
        cut = time.monotonic()
        fleet.inject(SYSID["b"], F.LinkLoss(duration=10_000))
        lost = gcs.wait_for(lambda r: r["type"] == "event" and r.get("kind") == "vehicle_lost", timeout=60)
        seen = time.monotonic() - cut
        assert gcs.finish(timeout=90) == 0, gcs.stderr()
    assert lost["vehicle"] == "b" and "mission s" in lost["detail"]
    silent = float(lost["detail"].split("no heartbeat for ")[1].split(" mission s")[0])
    # 1 wall second of floor (20 mission s) plus a tick and a heartbeat period (1/20 wall s each);
    # before issue 22 it was 5 wall seconds, 100 mission seconds
    assert 20.0 <= silent < 40.0, lost
    assert seen < 4.0, f"lost {seen:.1f} wall s after the cut"
    times = [r["time"] for r in gcs.lines() if r.get("time") is not None]
    assert times == sorted(times), "records out of time order"
    assert gcs.of("finished")[-1]["status"] == "complete"
