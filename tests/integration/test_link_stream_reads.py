"""The stream and datagram reads under the link: Nagle off, reads handed over whole and in order, a dropped
tcp:// connection made again (the transport reads in the socket's own callback, into one reused buffer)."""

from __future__ import annotations

import asyncio
import socket

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from tests.conftest import until
from vehicles.link import open_link
from vehicles.link.codec import Decoder, Encoder
from vehicles.link.transport import READ, open_transport

pytestmark = pytest.mark.slow


def heartbeat(sysid: int) -> bytes:
    return Encoder(sysid=sysid, compid=1).encode(
        mavlink.MAVLink_heartbeat_message(
            mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, mavlink.MAV_STATE_STANDBY, 3
        )
    )


async def test_a_tcp_link_sends_without_nagle_and_reads_a_burst_whole_and_in_order():
    writers: list[asyncio.StreamWriter] = []
    server = await asyncio.start_server(lambda r, w: writers.append(w), "127.0.0.1", 0)
    port = server.sockets[0].getsockname()[1]
    got: list[bytes] = []
    transport = await open_transport(f"tcp://127.0.0.1:{port}", lambda data, peer: got.append(data))
    try:
        await until(lambda: writers)
        # Nagle would hold a small reply until the vehicle's delayed ACK of the one before
        assert transport.socket.getsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY) == 1
        burst = bytes(range(256)) * 1200  # 300 KiB: several reads into the one buffer
        writers[0].write(burst)
        await until(lambda: sum(map(len, got)) >= len(burst))
        assert b"".join(got) == burst  # no read overwritten by the next one
        assert all(isinstance(chunk, bytes) and len(chunk) <= READ for chunk in got)
    finally:
        transport.close()
        server.close()


async def test_a_tcpin_link_accepts_without_nagle():
    got: list[bytes] = []
    transport = await open_transport("tcpin://127.0.0.1:0", lambda data, peer: got.append(data))
    try:
        _, writer = await asyncio.open_connection(*transport.local_address)
        await until(lambda: transport.socket is not None)
        assert transport.socket.getsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY) == 1
        writer.write(b"\xfd" * 10)
        await until(lambda: got)
        assert got == [b"\xfd" * 10]
        writer.close()
    finally:
        transport.close()


async def test_a_udp_link_reads_the_largest_datagram_whole():
    got: list[bytes] = []
    transport = await open_transport("udpin://127.0.0.1:0", lambda data, peer: got.append(data))
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.sendto(b"\x01" * 65507, transport.local_address)  # the most an IPv4 datagram holds
            await until(lambda: got)
        assert [len(d) for d in got] == [65507]
    finally:
        transport.close()


async def test_a_tcp_link_whose_vehicle_drops_the_connection_connects_again():
    conns: list[tuple[asyncio.StreamReader, asyncio.StreamWriter]] = []
    server = await asyncio.start_server(lambda r, w: conns.append((r, w)), "127.0.0.1", 0)
    port = server.sockets[0].getsockname()[1]
    async with open_link(f"tcp://127.0.0.1:{port}", heartbeat_interval=None) as link:
        await until(lambda: conns)
        conns[0][1].write(heartbeat(31))
        await link.vehicles.wait(31, timeout=20)
        conns[0][1].close()  # the autopilot rebooted
        await until(lambda: len(conns) == 2, timeout=20)
        assert link.transport.connects == 2
        assert link.transport.error == "the vehicle closed the connection"
        conns[1][1].write(heartbeat(32))
        await link.vehicles.wait(32, timeout=20)
        link.send(mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS, 8, 0, 0, 0, 3))
        decoder, kinds = Decoder(), []  # what the new connection carries: its telemetry request, our heartbeat
        while "HEARTBEAT" not in kinds:
            data = await asyncio.wait_for(conns[1][0].read(4096), timeout=20)
            kinds += [m.get_type() for m in decoder.feed(data)]
    server.close()
