"""Our link against the `sitl_stub` vehicles (an independent, ArduPilot-like vehicle) over real UDP."""

from __future__ import annotations

import asyncio

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_stub import faults as F
from sitl_stub.fleet import StubFleet
from sitl_stub.vehicle import VehicleSpec
from tests.conftest import until
from vehicles.items import MissionItem
from vehicles.link import CommandRejected, TransferStats, open_link

pytestmark = pytest.mark.slow
LAT, LON = 43.565, 1.474


def copter_items(n: int) -> list[MissionItem]:
    home = MissionItem(seq=0, command=16, frame=0, x=LAT, y=LON, z=150.0)
    takeoff = MissionItem(seq=1, command=mavlink.MAV_CMD_NAV_TAKEOFF, x=LAT, y=LON, z=20.0)
    rest = [MissionItem(seq=i, command=16, x=LAT + i * 2e-6, y=LON + i * 2e-6, z=20.0) for i in range(2, n)]
    return [home, takeoff, *rest]


async def test_four_stub_vehicles_on_one_port_upload_and_verify_under_20_percent_loss():
    specs = [
        VehicleSpec(kind=k, sysid=s, lat=LAT, lon=LON, alt=150.0)
        for s, k in ((1, "copter"), (2, "copter"), (3, "rover"), (4, "rover"))
    ]
    faults = [
        F.ScheduledFault(at=0.0, vehicle=None, fault=F.PacketLoss(rate=0.2)),
        F.ScheduledFault(at=0.0, vehicle=None, fault=F.Duplication(rate=0.1)),
    ]
    async with open_link("udpin://127.0.0.1:0") as link:
        port = link.transport.local_address[1]
        with StubFleet(
            specs, link=f"udpin://127.0.0.1:{port}", faults=faults, ardupilot_legacy=True, seed=3
        ).run_in_thread() as fleet:
            for s in (1, 2, 3, 4):
                await link.vehicles.wait(s, timeout=30)
            assert [v.kind for v in link.registry.vehicles()] == ["copter", "copter", "rover", "rover"]
            items = copter_items(15)
            stats = await asyncio.gather(*(link.mission.upload(s, items) for s in (1, 2, 3, 4)))
            assert all(isinstance(st, TransferStats) and st.items == 15 for st in stats)
            await asyncio.gather(*(link.mission.verify(s, items) for s in (1, 2, 3, 4)))  # home at 0 is skipped
            for s in (1, 2, 3, 4):
                stored = fleet.state(s).mission
                assert [it.command for it in stored[1:]] == [it.command for it in items[1:]]
            assert sum(st.resent for st in stats) > 0  # the loss was real


async def test_arm_refused_until_ready_then_modes_start_and_current_item():
    spec = VehicleSpec(kind="copter", sysid=1, lat=LAT, lon=LON, alt=150.0)
    async with open_link("udpin://127.0.0.1:0") as link:
        port = link.transport.local_address[1]
        with StubFleet(
            [spec], link=f"udpin://127.0.0.1:{port}", speedup=5, ready_after=2.0, ardupilot_legacy=True
        ).run_in_thread() as fleet:
            await link.vehicles.wait(1, timeout=30)
            await link.mission.upload(1, copter_items(10))
            await link.command.set_mode(1, "GUIDED")
            assert link.registry.get(1).mode == "GUIDED"
            attempts = await link.command.arm(1)
            assert fleet.state(1).armed and link.registry.get(1) is not None
            if attempts > 1:  # refused while the stub was not ready yet: the reason was heard
                assert any(t.startswith("Arm:") for t in fleet.state(1).statustexts)
            await link.command.set_mode(1, "AUTO")
            await link.mission.start(1)
            await link.mission.set_current(1, 3)
            await until(lambda: (link.registry.get(1).current_seq or 0) >= 3)
            assert fleet.state(1).current_seq >= 3
            with pytest.raises(CommandRejected):
                await link.command.set_mode(1, "NO_SUCH_MODE")
