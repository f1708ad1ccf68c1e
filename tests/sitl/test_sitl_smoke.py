"""The harness itself: SITL starts only inside a private namespace, and the GCS reaches it there."""

from __future__ import annotations

import pytest

from gcs.netns import SitlError, only_loopback
from gcs.sitl import SitlFleet, SitlVehicle
from tests.sitl.conftest import SPEEDUP, in_netns
from vehicles.link import open_link

COPTER = SitlVehicle(name="a", kind="copter", sysid=7, instance=0, lat=43.565, lon=1.474)


def test_sitl_refuses_to_start_outside_a_private_namespace(netns):
    assert not only_loopback()  # this thread: the machine's own namespace
    with pytest.raises(SitlError, match="outside a private network namespace"):
        SitlFleet([COPTER]).start()
    assert in_netns(netns, only_loopback)


def test_a_copter_in_the_namespace_is_heard_as_ardupilot(netns):
    async def body():
        async with open_link(COPTER.url) as link:
            state = await link.vehicles.wait_ready(COPTER.sysid, timeout=30)
            return state.firmware.name, state.kind, state.booting

    def run():
        with SitlFleet([COPTER], speedup=SPEEDUP):
            import asyncio

            return asyncio.run(body())

    assert in_netns(netns, run, timeout=90) == ("ArduPilot", "copter", False)
