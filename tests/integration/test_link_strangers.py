"""Spoofed sysids over real UDP on 127.0.0.1 (issue 24, 1): one heartbeat each from 254 sysids the mission
does not name. A link that serves every sysid heard sends them stream requests and heartbeats for as long
as it runs; one that serves the mission's sysids sends them nothing, keeps a bounded table and warns once."""

from __future__ import annotations

import asyncio
import logging

import pytest

from sitl_stub.transport import Encoder as StubEncoder
from tests.conftest import until
from tests.integration.test_link_security import RawSocket, heartbeat
from vehicles.link import open_link
from vehicles.link.peers import STRANGERS_KEPT

pytestmark = pytest.mark.slow
SPOOFED = range(2, 256)  # 254 sysids (255 is the GCS's own: dropped before the peers look at it)
ROUNDS = 25  # GCS heartbeats (0.2 s apart) the spoofer is listened to for: 5 s, past STREAMS_STALE (3 s)


def beats(sock: RawSocket) -> int:
    """How many of the datagrams `sock` got so far are our heartbeat."""
    return sum(1 for d in sock.drain() if len(d) > 7 and d[0] == 0xFD and d[7:10] == b"\x00\x00\x00")


async def datagrams_to_spoofer(serve) -> tuple[int, object]:
    """What a link sends a spoofer that heartbeated once for each of SPOOFED, over ROUNDS heartbeat rounds."""
    vehicle, spoofer = RawSocket(), RawSocket()
    try:
        async with open_link("udpin://127.0.0.1:0", heartbeat_interval=0.2, serve=serve) as link:
            gcs = link.transport.local_address
            real = StubEncoder(1, 1)

            async def beat() -> None:
                while True:
                    vehicle.send(real.encode(heartbeat(0)), gcs)
                    await asyncio.sleep(0.2)

            task = asyncio.get_running_loop().create_task(beat())
            try:
                await link.vehicles.wait(1, timeout=30)
                for sysid in SPOOFED:
                    spoofer.send(StubEncoder(sysid, 1).encode(heartbeat(0)), gcs)  # once each: 254 datagrams
                heard = len(SPOOFED) - 1  # 255 is our own sysid
                await until(
                    lambda: len(link.registry.vehicles()) - 1 + link.peers.strangers_dropped >= heard,
                    what="every spoofed heartbeat read",
                )
                # listened to for ROUNDS of our heartbeats as the real vehicle hears them (past STREAMS_STALE)
                start = beats(vehicle)
                await until(
                    lambda: spoofer.drain() is not None and beats(vehicle) >= start + ROUNDS,
                    timeout=60,
                    what="heartbeats",
                )
                assert link.peers.address(1) == vehicle.address  # the real vehicle is served throughout
                return len(spoofer.drain()), link
            finally:
                task.cancel()
    finally:
        vehicle.close()
        spoofer.close()


async def test_spoofed_sysids_the_mission_does_not_name_get_nothing_and_cost_a_bounded_table(caplog):
    caplog.set_level(logging.WARNING, logger="vehicles.link")
    before, _ = await datagrams_to_spoofer(serve=None)  # every sysid heard is served (the code before)
    caplog.clear()
    after, link = await datagrams_to_spoofer(serve={1})
    print(f"datagrams to the spoofer in {ROUNDS} heartbeat rounds: {before} served, {after} not")
    # served: a stream request per firmware stream for each sysid at once, again each STREAMS_STALE, and our
    # heartbeat every round: well over one datagram per spoofed sysid, and on until the link closes
    assert before > 2 * len(SPOOFED)
    assert after == 0
    assert len(link.peers.strangers()) == STRANGERS_KEPT and link.peers.strangers_dropped == len(SPOOFED) - 1
    assert [s.sysid for s in link.peers.strangers()] == list(SPOOFED)[:STRANGERS_KEPT]
    assert {v.sysid for v in link.registry.vehicles()} == {1}  # no registry entry for any of them
    warned = [r for r in caplog.records if "not a vehicle of the mission" in r.getMessage()]
    assert len(warned) == 1
