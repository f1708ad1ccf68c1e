"""Our link against mavsdk's `mission_raw_server` acting as the vehicle: an independent implementation
of the vehicle side of the mission protocol, over real UDP and TCP sockets on 127.0.0.1."""

from __future__ import annotations

import asyncio
import contextlib
import socket
import threading
import time

import pytest
from mavsdk import ComponentType, Configuration, Mavsdk
from mavsdk.plugins.mission_raw_server import MissionRawServer
from pymavlink import mavutil

from tests.conftest import until
from tests.harness import free_port
from vehicles.items import MissionItem, equal_on_wire
from vehicles.link import LinkClosed, ProtocolTimeouts, TransferStats, TransferTimeout, open_link

pytestmark = pytest.mark.slow


def items(n: int) -> list[MissionItem]:
    return [
        MissionItem(
            seq=i,
            command=16 if i % 5 else 19,
            x=43.565 + i * 1.1e-5,
            y=1.474 + i * 0.9e-5,
            z=20.0 + i,
            param1=float(i % 4),
            param4=None if i % 2 else 45.0,
        )
        for i in range(n)
    ]


class MavsdkVehicle:
    """A mavsdk instance configured as autopilot (compid 1) of `sysid`, serving missions."""

    def __init__(self, sysid: int, url: str) -> None:
        self.sysid = sysid
        self.mavsdk = Mavsdk(Configuration.create_manual(sysid, 1, True))
        self.mavsdk.add_any_connection(url)
        self.server = MissionRawServer(self.mavsdk.server_component_by_type(ComponentType.AUTOPILOT))
        self._lock = threading.Lock()
        self.missions: list[list] = []
        self.server.subscribe_incoming_mission(self._incoming)
        self.destroyed = False

    def _incoming(self, result, plan, _user) -> None:  # called on mavsdk's thread
        with self._lock:
            self.missions.append(list(plan.mission_items))

    def last_mission(self) -> list:
        with self._lock:
            return self.missions[-1] if self.missions else []

    def destroy(self) -> None:
        if not self.destroyed:
            self.destroyed = True
            self.mavsdk.destroy()


@contextlib.contextmanager
def vehicles(url: str, sysids):
    fleet = [MavsdkVehicle(s, url) for s in sysids]
    try:
        yield fleet
    finally:
        for v in fleet:
            v.destroy()


async def test_100_items_to_mission_raw_server_upload_and_verify(tmp_path):
    tlog = tmp_path / "link.tlog"
    mission = items(100)
    async with open_link("udpin://127.0.0.1:0", tlog=str(tlog)) as link:
        port = link.transport.local_address[1]
        with vehicles(f"udpout://127.0.0.1:{port}", [1]) as (vehicle,):
            state = await link.vehicles.wait(1, timeout=20)
            assert state.compid == 1
            times = []
            for _ in range(9):  # the same upload repeated, for a steadier figure
                started = time.perf_counter()
                stats = await link.mission.upload(1, mission)
                times.append(time.perf_counter() - started)
            await until(lambda: len(vehicle.missions) == 9 and len(vehicle.last_mission()) == 100)
            got = vehicle.last_mission()
            for ours, theirs in zip(mission, got, strict=True):
                assert (theirs.seq, theirs.command, theirs.x, theirs.y) == (ours.seq, ours.command, *ours.wire_xy())
            back = await link.mission.verify(1, mission)
            assert len(back) == 100 and all(equal_on_wire(a, b) for a, b in zip(mission, back, strict=True))
    assert isinstance(stats, TransferStats) and stats.items == 100
    times.sort()
    print(
        f"\n100 items to mavsdk mission_raw_server over UDP: median {times[4] * 1000:.1f} ms, "
        f"min {times[0] * 1000:.1f} ms, max {times[-1] * 1000:.1f} ms (9 uploads)"
    )
    # The recording is a tlog pymavlink can replay, with both directions in it.
    reader = mavutil.mavlink_connection(str(tlog))
    kinds: dict[str, int] = {}
    while (m := reader.recv_match()) is not None:
        kinds[m.get_type()] = kinds.get(m.get_type(), 0) + 1
    assert kinds["MISSION_ITEM_INT"] >= 200  # 100 up, 100 down
    assert kinds["MISSION_COUNT"] >= 2 and kinds["MISSION_ACK"] >= 2 and kinds["HEARTBEAT"] >= 2


async def test_several_vehicles_on_one_port_upload_at_once_and_one_that_vanishes_fails_alone():
    # Shorter than the spec's timeouts so the vanished vehicle is given up in ~3 s, not ~8 s.
    async with open_link("udpin://127.0.0.1:0", timeouts=ProtocolTimeouts(ack_timeout=0.6, item_timeout=0.15)) as link:
        port = link.transport.local_address[1]
        with vehicles(f"udpout://127.0.0.1:{port}", [1, 2, 3, 4]) as fleet:
            for v in fleet:
                await link.vehicles.wait(v.sysid, timeout=20)
            assert [s.sysid for s in link.registry.vehicles()] == [1, 2, 3, 4]
            mission = items(60)

            def kill_3(progress):
                if progress.done == 20:
                    fleet[2].destroy()

            results = await asyncio.gather(
                *(link.mission.upload(v.sysid, mission, progress=kill_3 if v.sysid == 3 else None) for v in fleet),
                return_exceptions=True,
            )
            assert isinstance(results[2], TransferTimeout) and results[2].sysid == 3, results[2]
            assert "after item 2" in str(results[2])  # the last item it asked for, about 20 of 60
            for v, r in zip(fleet, results, strict=True):
                if v.sysid != 3:
                    assert isinstance(r, TransferStats), r
                    await until(lambda v=v: len(v.last_mission()) == 60)
            verified = await asyncio.gather(*(link.mission.verify(s, mission) for s in (1, 2, 4)))
            assert [len(v) for v in verified] == [60, 60, 60]


async def test_tcp_link_to_a_listening_vehicle_and_the_vehicle_closing_it():
    port = free_port(socket.SOCK_STREAM)
    with vehicles(f"tcpin://127.0.0.1:{port}", [7]) as (vehicle,):
        async with open_link(f"tcp://127.0.0.1:{port}") as link:
            await link.vehicles.wait(7, timeout=20)
            await link.mission.upload(7, items(30))
            await link.mission.verify(7, items(30))

            def close(progress):
                if progress.done == 10:
                    vehicle.destroy()

            with pytest.raises((LinkClosed, TransferTimeout)):
                await link.mission.upload(7, items(30), progress=close)
