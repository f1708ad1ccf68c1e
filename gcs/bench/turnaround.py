"""Where an upload's round trips go on the wire: ours and mavsdk's uploads to one ArduCopter SITL, the TCP
segments of 127.0.0.1:5760 captured on loopback with kernel timestamps, each exchange split into the client's
turnaround (MISSION_REQUEST out of SITL to the MISSION_ITEM_INT back) and SITL's (that item to the next request).

    unshare -n python -m gcs.bench.turnaround [--uploads N] [--clients ours,mavsdk,...] [--speedup K]

Root in a private network namespace (`unshare -n`: an AF_PACKET socket sees its loopback only). Prints, for
each connection, the medians and how often SITL took the item at once against how fast the client answered.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import signal
import socket
import statistics
import struct
import subprocess
import sys
import tempfile
import threading
from collections import defaultdict
from pathlib import Path

_ETH_P_ALL = 3
_SO_TIMESTAMPNS = 35  # Linux; not in Python's socket module
_SITL_PORT = 5760
_REQUESTS = {40, 51}  # MISSION_REQUEST, MISSION_REQUEST_INT
_ITEMS = {39, 73}  # MISSION_ITEM, MISSION_ITEM_INT
_ACK = 47  # MISSION_ACK
_FAST_MS = 2.0  # SITL's answer within this: the item taken in the loop pass that asked for it


def _msgids(payload: bytes) -> list[int]:
    """The message ids of the MAVLink frames a TCP segment starts a frame at (the headers only)."""
    ids, i = [], 0
    while i < len(payload):
        if payload[i] == 0xFD and i + 10 <= len(payload):
            ids.append(payload[i + 7] | payload[i + 8] << 8 | payload[i + 9] << 16)
            i += 12 + payload[i + 1] + (13 if payload[i + 2] & 1 else 0)
        elif payload[i] == 0xFE and i + 6 <= len(payload):
            ids.append(payload[i + 5])
            i += 8 + payload[i + 1]
        else:
            i += 1
    return ids


def capture(out: str) -> None:
    """Write the TCP segments to and from SITL's port on `lo` to `out` as JSON lists (kernel time ns, from
    SITL, client port, message ids) when SIGTERM comes. Its own process: a thread would take the GIL from
    the client measured."""
    segments: list[tuple[int, bool, int, list[int]]] = []
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    sock = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.htons(_ETH_P_ALL))
    sock.bind(("lo", 0))
    sock.setsockopt(socket.SOL_SOCKET, _SO_TIMESTAMPNS, 1)
    sock.settimeout(0.2)
    print("capturing", flush=True)
    while not stop.is_set():
        try:
            data, anc, _, addr = sock.recvmsg(65536, 1024)
        except (TimeoutError, InterruptedError):
            continue
        if addr[2] != socket.PACKET_HOST:
            continue  # loopback shows each packet twice: keep the arriving copy
        stamp = next((struct.unpack("qq", d[:16]) for _, kind, d in anc if kind == _SO_TIMESTAMPNS), None)
        ip = data[14:]
        if stamp is None or ip[0] >> 4 != 4 or ip[9] != socket.IPPROTO_TCP:
            continue
        tcp = ip[(ip[0] & 15) * 4 :]
        sport, dport = struct.unpack("!HH", tcp[:4])
        payload = tcp[(tcp[12] >> 4) * 4 :]
        if _SITL_PORT in (sport, dport) and payload:
            from_sitl = sport == _SITL_PORT
            segments.append((stamp[0] * 10**9 + stamp[1], from_sitl, dport if from_sitl else sport, _msgids(payload)))
    Path(out).write_text(json.dumps(segments))


def exchanges(segments: list[tuple[int, bool, int, list[int]]]) -> dict[int, list[tuple[float, float]]]:
    """Per client port, each upload exchange as (client turnaround ms, SITL's turnaround after it ms)."""
    out: dict[int, list[tuple[float, float]]] = defaultdict(list)
    request: dict[int, int] = {}
    item: dict[int, tuple[int, float]] = {}
    for ns, from_sitl, port, ids in segments:
        if from_sitl and _ACK in ids:
            item.pop(port, None)  # the last item's answer is the ACK: no exchange
        if from_sitl and _REQUESTS & set(ids):
            if port in item:
                sent, client_ms = item.pop(port)
                out[port].append((client_ms, (ns - sent) / 1e6))
            request[port] = ns
        elif not from_sitl and _ITEMS & set(ids) and port in request:
            item[port] = (ns, (ns - request.pop(port)) / 1e6)
    return out


def report(name: str, pairs: list[tuple[float, float]]) -> str:
    client = [c for c, _ in pairs]
    sitl = [s for _, s in pairs]
    fast = sum(1 for s in sitl if s < _FAST_MS)
    lines = [
        f"{name}: {len(pairs)} exchanges; client request->item median {statistics.median(client):.3f} ms "
        f"(p90 {sorted(client)[len(client) * 9 // 10]:.3f}); SITL item->request median "
        f"{statistics.median(sitl):.3f} ms, mean {statistics.mean(sitl):.3f}; taken at once {fast / len(pairs):.0%}"
    ]
    for lo, hi in ((0.0, 0.1), (0.1, 0.15), (0.15, 0.2), (0.2, 1e9)):
        part = [s for c, s in pairs if lo <= c < hi]
        if part:
            taken = sum(1 for s in part if s < _FAST_MS) / len(part)
            upper = f"{hi:.2f}" if hi < 1e9 else "+"
            lines.append(f"    client {lo:.2f}-{upper} ms: {len(part):4d} exchanges, SITL took {taken:.0%} at once")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    from gcs.bench.ardupilot import _boot
    from gcs.bench.clients import SYSID, ardupilot_items, quiet_mavsdk, upload_mavsdk, upload_ours
    from gcs.bench.link import LAT, LON
    from gcs.netns import loopback_up, only_loopback
    from gcs.sitl import SitlFleet, SitlVehicle

    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--uploads", type=int, default=4, help="timed uploads per connection (default 4)")
    p.add_argument("--clients", default="ours,mavsdk,ours,mavsdk", help="connections in turn (ours, mavsdk)")
    p.add_argument("--speedup", type=float, default=1.0, help="SITL --speedup (default 1: real time)")
    p.add_argument("--capture", metavar="FILE", help=argparse.SUPPRESS)  # the capturing child process
    args = p.parse_args(argv)
    if not only_loopback():
        p.error("run it in a private network namespace: unshare -n python -m gcs.bench.turnaround")
    if args.capture:
        capture(args.capture)
        return 0
    loopback_up()
    quiet_mavsdk()
    items = ardupilot_items(100)
    vehicle = SitlVehicle(name="bench", kind="copter", sysid=SYSID, instance=0, lat=LAT, lon=LON)
    runs: list[tuple[str, list[float]]] = []
    with tempfile.TemporaryDirectory() as tmp, SitlFleet([vehicle], speedup=args.speedup):
        _boot(vehicle.url, items)
        out = str(Path(tmp) / "segments.json")
        child = subprocess.Popen(
            [sys.executable, "-m", "gcs.bench.turnaround", "--capture", out], stdout=subprocess.PIPE, text=True
        )
        assert child.stdout is not None
        child.stdout.readline()  # "capturing"
        try:
            for client in args.clients.split(","):
                upload = upload_ours if client == "ours" else upload_mavsdk
                runs.append((client, asyncio.run(upload(vehicle.url, items, args.uploads))))
        finally:
            child.terminate()
            child.wait()
        segments = json.loads(Path(out).read_text())
    per_port = exchanges(segments)
    # one connection a client, in capture order: a warm-up and the timed uploads, 99 exchanges each
    ports = [port for port, pairs in per_port.items() if len(pairs) >= 90 * (args.uploads + 1)]
    for (client, seconds), port in zip(runs, ports, strict=False):
        print(f"{client}: uploads {', '.join(f'{s * 1000:.0f}' for s in seconds)} ms")
        print(report(f"  {client} (port {port})", per_port[port]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
