"""The radio budget measured from real PX4 SITL (SIH quad and Ackermann rover, one udpin link, real time): on
`lan` PX4 streams its "normal" mode set beside what the GCS asks; on `sik` the link turns those off and each
vehicle stays within its share of a SiK radio. PX4 runs in the test's private network namespace."""

from __future__ import annotations

import asyncio

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.px4_sitl import GCS_URL
from tests.budget import listen
from tests.sitl.px4_missions import VEHICLES, beside_px4
from vehicles.firmware.base import STREAMS
from vehicles.link import open_link
from vehicles.link.profiles import UNASKED, telemetry_profile

pytestmark = pytest.mark.timeout(400)

READY = 90.0  # wall seconds a vehicle may take to boot on a loaded machine
SETTLE, WINDOW = 10.0, 20.0  # wall seconds: the streams asked for (and turned off), then measured


def test_sik_keeps_px4_within_its_share_of_a_sik_radio(px4_netns):
    sik = telemetry_profile("sik")

    async def body(_fleet):
        out = {}
        for name in ("lan", "sik"):  # lan first: sik must turn off what PX4 and lan left on
            async with open_link(GCS_URL, profile=name) as link:
                for v in VEHICLES:
                    await link.vehicles.wait_ready(v.sysid, timeout=READY)
                await listen(link, SETTLE)
                out[name] = (await listen(link, WINDOW), link.streams.turned_off)
            await asyncio.sleep(1.0)  # the closed socket's port is freed on a later turn of the loop
        return out

    out = beside_px4(px4_netns, VEHICLES, body, timeout=2 * (READY + SETTLE + WINDOW) + 60)
    share = sik.budget / sik.fits(STREAMS)
    (lan, _), (got, turned_off) = out["lan"], out["sik"]
    for v in VEHICLES:
        for name, r in (("lan", lan), ("sik", got)):
            print(f"PX4 {v.kind} on {name}: {r.rate(v.sysid):.0f} B/s ({r.table(v.sysid)})")
    for v in VEHICLES:
        assert got.hz(v.sysid, "GLOBAL_POSITION_INT") == pytest.approx(2.0, rel=0.25), got.table(v.sysid)
        unasked = {k for k in got.kinds[v.sysid] if getattr(mavlink, f"MAVLINK_MSG_ID_{k}", None) in UNASKED}
        assert unasked == set(), got.table(v.sysid)  # every default stream PX4 sent is off
        assert got.rate(v.sysid) <= share, got.table(v.sysid)
        assert got.rate(v.sysid) < lan.rate(v.sysid)
    assert turned_off > 0
