"""An export flown by MAVProxy itself on ArduCopter 4.7 SITL: `gcs export --format wpl` of the imported QGC plan
(tests/integration/data/qgc_field.plan), then in `mavproxy.py` (the PyPI package, driven on its stdin as an
operator types) `wp load`, `mode guided`, `arm throttle`, `mode auto`, `long MISSION_START`, and a `wp set` past
each NAV_LOITER_UNLIM hold (the points where this GCS releases the vehicle), until the last item, the landing,
is flown and the copter disarms on the ground."""

from __future__ import annotations

import re
import time
from pathlib import Path

import pytest

from gcs.sitl import SitlFleet, vehicles_for
from missions.loader import load_mission
from tests.harness import gcs
from tests.mavproxy import MAVPROXY, MavProxy
from tests.sitl.conftest import SPEEDUP, in_netns

pytestmark = pytest.mark.timeout(300)
PLAN = Path(__file__).parents[1] / "integration" / "data" / "qgc_field.plan"
LOITER_UNLIM, LAND = 17, 21


def commands_of(waypoints: Path) -> list[int]:
    """The MAV_CMD of each line of a QGC WPL 110 file, by sequence number."""
    return [int(line.split("\t")[3]) for line in waypoints.read_text().splitlines()[1:]]


@pytest.mark.skipif(MAVPROXY is None, reason="MAVProxy not installed (pip install MAVProxy)")
def test_mavproxy_loads_an_export_and_arducopter_flies_it_to_its_last_item(netns, tmp_path):
    mission = tmp_path / "field.yaml"
    r = gcs("import", str(PLAN), "--vehicle", "a", "--link", "tcp:127.0.0.1:5760", "--out", str(mission))
    assert r.returncode == 0, r.stderr
    r = gcs("export", str(mission), "--format", "wpl", "--out", str(tmp_path / "out"), "--workers", "1", "--quiet")
    assert r.returncode == 0, r.stderr
    waypoints = tmp_path / "out" / f"{PLAN.stem}.a.waypoints"  # the mission is named for the file
    commands = commands_of(waypoints)
    last = len(commands) - 1
    assert commands[last] == LAND and LOITER_UNLIM in commands
    (copter,) = vehicles_for(load_mission(mission))

    def body() -> tuple[list[str], list[int]]:
        with SitlFleet([copter], speedup=SPEEDUP):
            mp = MavProxy(f"--master={copter.url.replace('://', ':')}", state_dir=tmp_path)
            try:
                mp.expect(r"online system 1", 60)
                ack = "NO_SPACE"
                deadline = time.monotonic() + 60  # booting, ArduCopter refuses a mission ("Only 0 items")
                while ack == "NO_SPACE" and time.monotonic() < deadline:
                    since = len(mp.lines)
                    mp.say(f"wp load {waypoints}")
                    _, m = mp.expect(r"Got MISSION_ACK: TYPE_MISSION: (\w+)", 30, since)
                    ack = m.group(1)
                    if ack == "NO_SPACE":
                        time.sleep(1)
                assert ack == "ACCEPTED", mp.lines[-20:]
                mp.say("mode guided")
                mp.expect(r"^GUIDED>|Mode GUIDED", 30)
                armed = None
                deadline = time.monotonic() + 120  # ArduCopter refuses to arm until its EKF has a position
                while armed is None and time.monotonic() < deadline:
                    since = len(mp.lines)
                    mp.say("arm throttle")
                    try:
                        armed, _ = mp.expect(r"^ARMED$", 3, since)
                    except AssertionError:
                        continue
                assert armed is not None, mp.lines[-20:]
                mp.say("mode auto")
                mp.say("long MISSION_START")
                current, released = 0, []
                since = armed
                while current != last:  # each hold is released as an operator would, with `wp set`
                    since, m = mp.expect(r"^(?:\S+> )?waypoint (\d+)$", 120, since + 1)
                    current = int(m.group(1))
                    if commands[current] == LOITER_UNLIM:
                        mp.say(f"wp set {current + 1}")
                        released.append(current)
                mp.expect(r"^DISARMED$", 120, since)  # landed: ArduCopter disarms when the landing is done
                return list(mp.lines), released
            finally:
                mp.close()
                (tmp_path / "mavproxy.out").write_text("\n".join(mp.lines) + "\n")  # its console, to read after

    lines, released = in_netns(netns, body, timeout=280)
    holds = [i for i, c in enumerate(commands) if c == LOITER_UNLIM]
    assert released == holds  # every hold in the file's order, none skipped by the firmware
    assert any(re.search(rf"waypoint {last}$", ln) for ln in lines)
    assert any("Land" in ln for ln in lines), lines[-30:]  # ArduCopter's own "Mission: N Land"
