"""The radio budget measured from real ArduCopter and ArduRover 4.7 SITL (at speedup 1, so a second is a
second of the vehicle's streams): on `lan` they send today's rates and their own default streams; on `sik`
the link turns those off and each vehicle stays within its share of a SiK radio. SITL runs in the test's
private network namespace."""

from __future__ import annotations

import asyncio

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from tests.budget import listen
from tests.sitl.ardupilot_missions import beside_sitl, sitl_vehicles
from vehicles.firmware.base import STREAMS
from vehicles.link import open_link
from vehicles.link.profiles import UNASKED, telemetry_profile

pytestmark = pytest.mark.timeout(400)

READY = 90.0  # wall seconds a vehicle may take to boot on a loaded machine
SETTLE, WINDOW = 10.0, 20.0  # wall seconds: the streams asked for (and turned off), then measured


def test_sik_keeps_ardurover_and_arducopter_within_their_share_of_a_sik_radio(netns):
    vehicles = sitl_vehicles()
    sik = telemetry_profile("sik")

    async def measure(v, name: str):
        async with open_link(v.url, profile=name) as link:
            await link.vehicles.wait_ready(v.sysid, timeout=READY)
            await listen(link, SETTLE)
            since = link.registry.texts_heard
            got = await listen(link, WINDOW)
            texts = sorted({t.text for t in link.registry.texts(since)})
            return got, link.streams.turned_off, texts

    async def body(_fleet):
        out = {}
        for name in ("lan", "sik"):  # lan first: sik must turn off what the firmware and lan left on
            found = await asyncio.gather(*(measure(v, name) for v in vehicles))
            out[name] = dict(zip((v.name for v in vehicles), found, strict=True))
        return out

    out = beside_sitl(netns, vehicles, body, speedup=1, timeout=2 * (READY + SETTLE + WINDOW) + 60)
    share = sik.budget / sik.fits(STREAMS)
    for v in vehicles:
        lan, _, _ = out["lan"][v.name]
        got, turned_off, texts = out["sik"][v.name]
        for name, r in (("lan", lan), ("sik", got)):
            print(f"Ardu{v.kind} on {name}: {r.rate(v.sysid):.0f} B/s ({r.table(v.sysid)})")
        print(f"Ardu{v.kind}'s texts on sik: {texts}")
        assert got.hz(v.sysid, "GLOBAL_POSITION_INT") == pytest.approx(2.0, rel=0.25), got.table(v.sysid)
        assert lan.hz(v.sysid, "GLOBAL_POSITION_INT") == pytest.approx(4.0, rel=0.25), lan.table(v.sysid)
        unasked = {k for k in got.kinds[v.sysid] if getattr(mavlink, f"MAVLINK_MSG_ID_{k}", None) in UNASKED}
        assert unasked == set(), got.table(v.sysid)  # every default stream the firmware sent is off
        assert got.rate(v.sysid) <= share, got.table(v.sysid)
        assert got.rate(v.sysid) < lan.rate(v.sysid)
        if v.kind == "rover":  # ArduRover SITL streams its SRx defaults: the link had them to turn off
            assert turned_off > 0
