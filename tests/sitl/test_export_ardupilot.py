"""`gcs export --format wpl|qgc-plan` flown by ArduCopter 4.7 SITL: the copter's `.waypoints` with its
`.fence.waypoints` and `.rally.waypoints` loaded as MAVProxy's `wp/fence/rally load` do, and its `.plan` sent as
QGroundControl does (tests/mavproxy_way.py), each accepted and read back as ArduPilot keeps what was sent."""

from __future__ import annotations

import pytest

from gcs.sitl import SitlFleet
from tests.integration.test_export_upload import assert_kept, export, peer
from tests.sitl.ardupilot_missions import sitl_vehicles, write_mission
from tests.sitl.conftest import SPEEDUP, in_netns
from tests.sitl.test_upload_ardupilot import FENCED

pytestmark = pytest.mark.timeout(240)


def test_arducopter_takes_every_export_of_its_mission(netns, tmp_path):
    path = write_mission(tmp_path)
    path.write_text(path.read_text() + FENCED)
    out = tmp_path / "out"
    export(path, "wpl", out)
    export(path, "qgc-plan", out)
    copter = next(v for v in sitl_vehicles() if v.name == "a")
    link = copter.url.replace("://", ":")  # pymavlink's form: tcp:127.0.0.1:5760
    stem = out / "sitl-upload.a"

    def body():
        with SitlFleet([copter], speedup=SPEEDUP):
            files = ["--wp", f"{stem}.waypoints", "--fence", f"{stem}.fence.waypoints"]
            wpl = peer(link, copter.sysid, *files, "--rally", f"{stem}.rally.waypoints")
            return wpl, peer(link, copter.sysid, "--plan", f"{stem}.plan")

    wpl, plan = in_netns(netns, body, timeout=220)
    for result in (wpl, plan):
        assert_kept(result, 3, ("0", "1", "2"))
