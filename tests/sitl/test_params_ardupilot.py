"""The PARAM protocol (`link.params`) and the pre-flight failsafe check against real ArduCopter 4.7 SITL: a
parameter read, set and listed; what the copter will do if this GCS is lost, said from its own parameters."""

from __future__ import annotations

import time
from dataclasses import replace

import pytest

from gcs.preflight import failsafes
from tests.sitl.ardupilot_missions import beside_sitl, sitl_vehicles
from vehicles.link import CommandRejected, open_link

pytestmark = pytest.mark.timeout(200)
READY = 60.0


def test_params_and_the_gcs_loss_line_of_arducopter(netns):
    v = replace(next(v for v in sitl_vehicles() if v.kind == "copter"), instance=0)

    async def body(fleet):
        async with open_link(v.url) as link:
            await link.vehicles.wait_ready(v.sysid, timeout=READY)
            out = {"rtl_alt": await link.params.get(v.sysid, "RTL_ALT")}
            out["set_on"] = await link.params.set(v.sysid, "FS_GCS_ENABLE", 1)
            out["timeout"] = await link.params.set(v.sysid, "FS_GCS_TIMEOUT", 7)
            t = time.perf_counter()
            out["on"] = await failsafes(link, v.sysid, "a", "copter")
            out["check_s"] = time.perf_counter() - t
            out["set_off"] = await link.params.set(v.sysid, "FS_GCS_ENABLE", 0)
            out["off"] = await failsafes(link, v.sysid, "a", "copter")
            try:
                await link.params.get(v.sysid, "NO_SUCH_PARAM")
            except CommandRejected as e:
                out["missing"] = str(e)
            t = time.perf_counter()
            out["all"] = await link.params.list(v.sysid)
            out["list_s"] = time.perf_counter() - t
            return out

    out = beside_sitl(netns, [v], body, timeout=150)
    assert out["rtl_alt"].value == 1500 and isinstance(out["rtl_alt"].value, int)
    assert out["set_on"].value == 1 and out["timeout"].value == 7.0
    assert out["on"].line.startswith("a: GCS loss → RTL after 7 s;"), out["on"].line
    assert not out["on"].warning
    assert "RTL at 15 m" in out["on"].line
    assert out["off"].warning and out["off"].gcs_loss == "nothing (FS_GCS_ENABLE 0)"
    assert out["missing"] == f"vehicle {v.sysid} has no parameter NO_SUCH_PARAM"
    every = out["all"]
    assert len(every) > 500 and every["RTL_ALT"].value == 1500 and every["FS_GCS_ENABLE"].value == 0
    print(out["on"].line, f"| check {out['check_s']:.3f} s | {len(every)} parameters listed in {out['list_s']:.2f} s")
