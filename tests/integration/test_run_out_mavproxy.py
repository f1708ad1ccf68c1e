"""MAVProxy as the second GCS beside `gcs run --out`: stub vehicles over real UDP on 127.0.0.1, `mavproxy.py
--master=udpin:…` (sysid 250) hears every vehicle and reads their missions back with `wp list`, equal to what the
vehicles hold; reading changes nothing, and the run ends with `mission complete`."""

from __future__ import annotations

import re

import pytest

from sitl_stub.fleet import StubFleet
from tests.harness import GcsRun, free_port
from tests.integration.conftest import mission_on_free_port
from tests.mavproxy import MAVPROXY, MavProxy

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(MAVPROXY is None, reason="MAVProxy not installed (pip install MAVProxy)"),
]
OTHER = 250  # MAVProxy's sysid: not this GCS's 255, whose answers the link takes for itself


class SlowRun(GcsRun):
    time_scale = 5.0  # the mission lasts about 50 wall seconds: time for MAVProxy to read two missions
    max_seconds = 150.0
    finish_s = 180.0


NAV = (16, 17, 19, 21, 22)  # waypoint, loiters, land, take-off: x, y are a place


# a line of MAVProxy's `wp list` on its console: command, frame, lat, lon (10 decimals: degE7 exactly), alt, params
LISTED = re.compile(r"^(?:\S+> )?(\d+) (\d+) (-?\d+\.\d{10}) (-?\d+\.\d{10}) \S+ p1=")


def listed(lines: list[str]) -> list[tuple[int, int, int]]:
    """(command, lat degE7, lon degE7) of each item MAVProxy printed for `wp list`, in order (0, 0 off place)."""
    out = []
    for line in lines:
        m = LISTED.match(line)
        if m:
            command = int(m.group(1))
            place = (round(float(m.group(3)) * 1e7), round(float(m.group(4)) * 1e7)) if command in NAV else (0, 0)
            out.append((command, *place))
    return out


def test_mavproxy_through_out_hears_every_vehicle_and_reads_their_missions_back(tmp_path):
    path, _ = mission_on_free_port(tmp_path)
    port = free_port()
    state = tmp_path / "mavproxy"
    state.mkdir()
    with StubFleet.from_mission_file(
        path, speedup=SlowRun.time_scale, gcs_sysids=(255, OTHER)
    ).run_in_thread() as fleet:
        run = SlowRun(path, tmp_path, "--out", f"udpout:127.0.0.1:{port}")
        mp = MavProxy(f"--master=udpin:127.0.0.1:{port}", "--source-system", str(OTHER), state_dir=state)
        try:
            for sysid in (1, 2, 3, 4):
                mp.expect(rf"Detected vehicle {sysid}:1 on link 0", 60)
            for name in ("a", "b", "c", "d"):
                run.wait_for(lambda r, n=name: r.get("type") == "started" and r.get("vehicle") == n)
            read = {}
            for sysid in (1, 3):
                since = len(mp.lines)
                mp.say(f"vehicle {sysid}")  # MAVProxy's target: the first vehicle heard, unless told
                mp.expect(rf"Set vehicle {sysid} ", 30, since)
                mp.say("wp list")
                asked, m = mp.expect(r"Requesting (\d+) waypoints", 60, since)
                saved, _ = mp.expect(r"Saved \d+ waypoints to ", 60, asked)  # after the last item's line
                read[sysid] = (int(m.group(1)), listed(mp.lines[asked:saved]))
            held = {
                s: [(it.command, *((it.x, it.y) if it.command in NAV else (0, 0))) for it in fleet.state(s).mission]
                for s in (1, 3)
            }
            code = run.finish()
        finally:
            mp.close()
            if run.proc.poll() is None:
                run.kill()
    uploads = {r["vehicle"]: r["items"] for r in run.of("upload")}
    assert code == 0, run.stderr()
    assert "mission complete" in run.stderr()
    assert run.of("mission_changed") == []  # MAVProxy only read
    for sysid, name in ((1, "a"), (3, "c")):
        count, items = read[sysid]
        assert count == uploads[name] == len(held[sysid])
        # every item as the vehicle holds it, to the degE7; item 0 is home, where the vehicle answers its own
        assert len(items) == count and items[1:] == held[sysid][1:]
