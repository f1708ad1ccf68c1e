"""Transports over real sockets and a pty: udpin/udpout routing, MAVLink 2 signing, serial, errors."""

from __future__ import annotations

import contextlib
import os
import socket
import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from tests.conftest import until
from tests.link_frames import heartbeat as vehicle_heartbeat
from vehicles.link import LinkError, SigningKey, open_link
from vehicles.link.codec import Decoder, Encoder

pytestmark = pytest.mark.slow
KEY = SigningKey.parse("elaia test passphrase")


def heartbeat(enc: Encoder, mode: int = 0) -> bytes:
    return enc.encode(vehicle_heartbeat(mode, mavlink.MAV_TYPE_GROUND_ROVER))


def udp_socket() -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.setblocking(False)
    return s


def drain(sock: socket.socket, decoder: Decoder) -> list:
    out = []
    while True:
        try:
            data = sock.recv(4096)
        except BlockingIOError:
            return out
        out += decoder.feed(data, datagram=True)


async def test_udpin_routes_replies_to_each_vehicle_own_address():
    async with open_link("udpin://127.0.0.1:0", heartbeat_interval=0.05) as link:
        addr = link.transport.local_address
        socks = {sysid: udp_socket() for sysid in (1, 2)}
        for sysid, s in socks.items():
            s.sendto(heartbeat(Encoder(sysid=sysid, compid=1), mode=4), addr)
        await until(lambda: link.registry.get(1) and link.registry.get(2))
        assert link.registry.get(2).mode == "HOLD"
        decoders = {sysid: Decoder() for sysid in socks}
        link.send(
            mavlink.MAVLink_command_long_message(2, 1, mavlink.MAV_CMD_DO_PAUSE_CONTINUE, 0, 0, 0, 0, 0, 0, 0, 0),
            sysid=2,
        )
        got: dict[int, list] = {1: [], 2: []}

        def saw_gcs_heartbeats():
            for sysid, s in socks.items():
                got[sysid] += drain(s, decoders[sysid])
            return all(any(m.get_type() == "HEARTBEAT" for m in got[s]) for s in socks)

        await until(saw_gcs_heartbeats)
        hb = next(m for m in got[1] if m.get_type() == "HEARTBEAT")
        assert (hb.type, hb.autopilot, hb.get_srcSystem(), hb.get_srcComponent()) == (
            mavlink.MAV_TYPE_GCS,
            mavlink.MAV_AUTOPILOT_INVALID,
            255,
            190,
        )
        # commands reach only their vehicle's own address (each also gets its telemetry stream requests)
        commands = {
            sysid: {(m.target_system, m.command) for m in got[sysid] if m.get_type() == "COMMAND_LONG"} for sysid in got
        }
        assert (2, mavlink.MAV_CMD_DO_PAUSE_CONTINUE) in commands[2]
        assert all(target == sysid for sysid in got for target, _ in commands[sysid])
        assert (1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL) in commands[1]
        for s in socks.values():
            s.close()


async def test_udpout_and_signing_both_ways():
    vehicle_sock = udp_socket()
    port = vehicle_sock.getsockname()[1]
    async with open_link(f"udpout://127.0.0.1:{port}", signing_key=KEY, heartbeat_interval=0.05) as link:
        signed_decoder = Decoder(key=KEY, wall_time=time.time())
        frames: list[bytes] = []

        def gcs_spoke():
            try:
                data, _peer = vehicle_sock.recvfrom(4096)
            except BlockingIOError:
                return False
            frames.append(data)
            return True

        await until(gcs_spoke)
        assert frames[0][2] & mavlink.MAVLINK_IFLAG_SIGNED  # incompat flag: signed
        assert [m.get_type() for m in signed_decoder.feed(frames[0], datagram=True)] == ["HEARTBEAT"]
        assert Decoder(key=SigningKey.parse("another key"), wall_time=time.time()).feed(frames[0]) == []
        gcs_addr = link.transport.local_address
        # An unsigned vehicle and one with the wrong key are not heard; the right key is.
        vehicle_sock.sendto(heartbeat(Encoder(sysid=5, compid=1)), gcs_addr)
        vehicle_sock.sendto(
            heartbeat(Encoder(sysid=6, compid=1, key=SigningKey.parse("wrong"), wall_time=time.time())), gcs_addr
        )
        vehicle_sock.sendto(heartbeat(Encoder(sysid=7, compid=1, key=KEY, wall_time=time.time())), gcs_addr)
        await until(lambda: link.registry.get(7) is not None)
        await until(lambda: link.bad_frames() >= 2)  # both refused frames counted: nothing more is coming
        assert link.registry.get(5) is None and link.registry.get(6) is None
    vehicle_sock.close()


async def test_serial_link_on_a_pty():
    master, slave = os.openpty()
    os.set_blocking(master, False)
    try:
        async with open_link(f"serial://{os.ttyname(slave)}:57600", heartbeat_interval=0.05) as link:
            os.write(master, heartbeat(Encoder(sysid=3, compid=1), mode=10))
            await until(lambda: link.registry.get(3) is not None)
            assert link.registry.get(3).mode == "AUTO"
            decoder, seen = Decoder(), []

            def gcs_heartbeat():
                with contextlib.suppress(BlockingIOError):
                    seen.extend(decoder.feed(os.read(master, 4096)))
                return any(m.get_type() == "HEARTBEAT" for m in seen)

            await until(gcs_heartbeat)
    finally:
        os.close(master)
        os.close(slave)


async def test_opening_errors_are_link_errors(tmp_path):
    with pytest.raises(LinkError, match="expected a link"):
        async with open_link("udp://127.0.0.1:14550"):
            pass
    with pytest.raises(LinkError, match="cannot open"):
        async with open_link(f"serial://{tmp_path / 'no-such-tty'}:57600"):
            pass
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # bound, not listening: the connection is refused
        with pytest.raises(LinkError, match="cannot connect"):
            async with open_link(f"tcp://127.0.0.1:{port}"):
                pass
    with pytest.raises(LinkError, match="cannot open tlog"):
        async with open_link("udpin://127.0.0.1:0", tlog=str(tmp_path / "no-dir" / "x.tlog")):
            pass
    plain = tmp_path / "plain-file"
    plain.write_text("x")
    with pytest.raises(LinkError, match="not a serial port"):
        async with open_link(f"serial://{plain}:57600"):
            pass
