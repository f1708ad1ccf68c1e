"""Flood benchmark: datagrams from many new source ports at a udpin link on 127.0.0.1, the link's memory,
peer table and heartbeat rate before and after (issue 13, point 7: an amplification path).

One vehicle (a plain socket sending a heartbeat a second) is bound first; then N datagrams, each from a
socket of its own (half of them heartbeats claiming the vehicle's sysid, half garbage), are sent to the
link's port. Figures: the process's resident memory before and after, what the link keeps per peer, and
the GCS's datagrams per second (its heartbeats) after the flood, counted at its socket.

Runs on its own too (`python gcs/bench/flood.py`), with nothing but `vehicles.link`, so that the same
measurement can be made on an older checkout (PYTHONPATH=that checkout).
"""

from __future__ import annotations

import argparse
import asyncio
import gc
import json
import socket
import time
from dataclasses import asdict, dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from vehicles.link import open_link
from vehicles.link.codec import Encoder
from vehicles.link.transport import UdpTransport


@dataclass
class FloodFigures:
    datagrams: int
    rss_before_mb: float
    rss_after_mb: float
    peer_entries: int  # what the link and its transport keep per address after the flood
    gcs_datagrams_per_s: float  # everything the GCS sent after the flood, per second (its heartbeats)
    vehicle_heartbeats_per_s: float  # what of it reached the one real vehicle
    window_s: float


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--datagrams", type=int, default=20_000, help="datagrams, each from a new source port")
    p.add_argument("--window", type=float, default=3.0, help="seconds the GCS's sending is counted after the flood")
    p.add_argument("--json", metavar="FILE", help="also write the figures as JSON to FILE")


def _rss_mb() -> float:
    with open("/proc/self/status", encoding="ascii") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def _heartbeat(enc: Encoder, mode: int = 0) -> bytes:
    return enc.encode(
        mavlink.MAVLink_heartbeat_message(
            mavlink.MAV_TYPE_QUADROTOR,
            mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
            mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            mode,
            mavlink.MAV_STATE_STANDBY,
            3,
        )
    )


def _peer_entries(link) -> int:
    """Per-address state of the link and its transport, whichever version of them this is."""
    n = len(getattr(link.transport, "_peers", ()))  # the transport's table (older versions)
    n += len(getattr(link, "_decoders", {}))  # a decoder per address (older versions)
    peers = getattr(link, "peers", link)  # the bindings' own object (newer versions), or the link itself
    n += len(getattr(peers, "_peer_of", {})) + len(getattr(peers, "_claims", {}))
    return n


async def flood(datagrams: int, window: float) -> FloodFigures:
    async with open_link("udpin://127.0.0.1:0") as link:  # heartbeats at 1 Hz, the default
        transport = link.transport
        assert isinstance(transport, UdpTransport) and transport._udp is not None  # udpin:// opened its socket
        gcs = transport.local_address
        assert gcs is not None
        sent = [0]
        udp = transport._udp
        sendto = udp.sendto

        def counting(data, addr=None):
            sent[0] += 1
            return sendto(data, addr)

        udp.sendto = counting  # type: ignore[method-assign]  # the bench counts what the link sends, at the socket
        vehicle = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        vehicle.bind(("127.0.0.1", 0))
        vehicle.setblocking(False)
        venc = Encoder(sysid=1, compid=1)
        vehicle.sendto(_heartbeat(venc, 4), gcs)
        await link.vehicles.wait(1, timeout=10)
        gc.collect()
        rss_before = _rss_mb()
        spoof = Encoder(sysid=1, compid=1)
        for i in range(datagrams):
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
                s.bind(("127.0.0.1", 0))
                s.sendto(_heartbeat(spoof, 6) if i % 2 else b"\xfd\x10\x00\x00garbage from a new port", gcs)
            await asyncio.sleep(0)  # the link reads each one (asyncio reads a datagram per loop turn)
        await asyncio.sleep(0.5)
        gc.collect()
        rss_after = _rss_mb()
        entries = _peer_entries(link)
        while True:  # what the vehicle got so far does not count
            try:
                vehicle.recv(65536)
            except BlockingIOError:
                break
        sent[0], got, t0 = 0, 0, time.monotonic()
        while time.monotonic() - t0 < window:
            vehicle.sendto(_heartbeat(venc, 4), gcs)  # the vehicle keeps talking, at 5 Hz
            await asyncio.sleep(0.2)
            while True:
                try:
                    data = vehicle.recv(65536)
                except BlockingIOError:
                    break
                got += data[7] == mavlink.MAVLINK_MSG_ID_HEARTBEAT and data[5] == 255
        elapsed = time.monotonic() - t0
        vehicle.close()
        return FloodFigures(
            datagrams=datagrams,
            rss_before_mb=round(rss_before, 1),
            rss_after_mb=round(rss_after, 1),
            peer_entries=entries,
            gcs_datagrams_per_s=round(sent[0] / elapsed, 1),
            vehicle_heartbeats_per_s=round(got / elapsed, 2),
            window_s=round(elapsed, 2),
        )


def report(fig: FloodFigures) -> list[str]:
    return [
        f"gcs bench flood: {fig.datagrams} datagrams from new source ports at a udpin link on 127.0.0.1",
        f"  resident memory: {fig.rss_before_mb:.1f} MB before, {fig.rss_after_mb:.1f} MB after "
        f"(+{fig.rss_after_mb - fig.rss_before_mb:.1f} MB)",
        f"  per-address entries kept by the link: {fig.peer_entries}",
        f"  GCS datagrams sent per second after the flood: {fig.gcs_datagrams_per_s:g} "
        f"(the vehicle got {fig.vehicle_heartbeats_per_s:g} GCS heartbeats/s; over {fig.window_s:g} s)",
    ]


def run(args: argparse.Namespace) -> int:
    fig = asyncio.run(flood(args.datagrams, args.window))
    for line in report(fig):
        print(line, flush=True)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(asdict(fig), f, indent=2)
    return 0


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_arguments(parser)
    raise SystemExit(run(parser.parse_args()))
