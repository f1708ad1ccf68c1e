"""The telemetry profile a link asks for, measured on the wire from stub vehicles over real UDP: `lan` keeps
today's rates, `sik` halves the position rate and stays within each vehicle's share of a SiK radio."""

from __future__ import annotations

import pytest

from sitl_stub.fleet import StubFleet
from sitl_stub.vehicle import VehicleSpec
from tests.budget import listen
from vehicles.firmware.base import STREAMS
from vehicles.link import open_link
from vehicles.link.profiles import telemetry_profile

pytestmark = pytest.mark.slow
LAT, LON = 43.565, 1.474
SETTLE, WINDOW = 3.0, 10.0  # wall seconds: the streams asked for and running, then measured


@pytest.mark.parametrize("name", ["lan", "sik"])
async def test_stub_vehicles_send_what_the_links_profile_asks(name):
    profile = telemetry_profile(name)
    specs = [VehicleSpec(kind=k, sysid=s, lat=LAT, lon=LON, alt=150.0) for s, k in ((1, "copter"), (2, "rover"))]
    async with open_link("udpin://127.0.0.1:0", profile=name) as link:
        port = link.transport.local_address[1]
        with StubFleet(specs, link=f"udpin://127.0.0.1:{port}", ardupilot_legacy=True).run_in_thread():
            for s in (1, 2):
                await link.vehicles.wait(s, timeout=30)
            await listen(link, SETTLE)
            got = await listen(link, WINDOW)
    position = profile.streams(STREAMS)[next(iter(STREAMS))]  # GLOBAL_POSITION_INT's Hz on this profile
    for s in (1, 2):
        print(f"stub sysid {s} on {name}: {got.rate(s):.0f} B/s ({got.table(s)})")
        assert got.hz(s, "GLOBAL_POSITION_INT") == pytest.approx(position, rel=0.25), got.table(s)
        # MAVLink 2 trims trailing zeros: never more than the full frames the profile counts
        assert got.rate(s) <= profile.vehicle_bytes(STREAMS) * 1.05, got.table(s)
        if profile.budget is not None:
            assert got.rate(s) <= profile.budget / profile.fits(STREAMS)
