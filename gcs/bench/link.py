"""Link benchmark: mission uploads to stub vehicles over UDP on 127.0.0.1, ours beside mavsdk's
(with --ardupilot: to ArduPilot SITL, beside mavsdk's and a pymavlink uploader; see gcs.bench.ardupilot;
with --px4: to PX4 SITL, beside mavsdk's; see gcs.bench.px4).

Measures one 100-item upload to one vehicle, 50 vehicles uploaded at once, both again under 20 %
packet loss each way (every upload must complete and verify), and mavsdk's `mission_raw` uploading
the same 100 items to the same stub vehicle in the same run, for the ratio ours / mavsdk.

The side-by-side runs in rounds, each against a fresh stub process, ours first in one round and
mavsdk first in the next: on a shared machine the load drifts within seconds, and a stub keeps
sending to a GCS that has gone (as a UDP vehicle must), which slows whoever comes second. Each
side has one untimed warm-up upload per round (first-use costs of either library).
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path

from vehicles.items import MissionItem
from vehicles.link import ProtocolTimeouts, open_link

LAT, LON = 43.565, 1.474
TARGETS = {"one_100_s": 0.5, "ratio_vs_mavsdk": 1.5, "fleet_50_s": 5.0}


@dataclass
class Figures:
    items: int
    repeats: int
    rounds: int = 1
    one_100_s: list[float] = field(default_factory=list)
    mavsdk_100_s: list[float] = field(default_factory=list)
    round_ratios: list[float] = field(default_factory=list)  # ours / mavsdk, median against median, per round
    fleet_50_s: float | None = None
    fleet_50_verified: int = 0
    lossy_one_100_s: float | None = None
    lossy_one_verified: bool = False
    lossy_fleet_50_s: float | None = None
    lossy_fleet_50_verified: int = 0
    notes: list[str] = field(default_factory=list)


def make_items(n: int) -> list[MissionItem]:
    """Home, then a zigzag of waypoints and timed loiters: what a long survey plan looks like."""
    out = [MissionItem(seq=0, command=16, frame=0, x=LAT, y=LON, z=0.0)]
    for i in range(1, n):
        out.append(
            MissionItem(
                seq=i,
                command=19 if i % 10 == 0 else 16,
                frame=3,
                x=LAT + (i // 10) * 1e-4,
                y=LON + (i % 10) * 1e-4,
                z=30.0,
                param1=5.0 if i % 10 == 0 else 0.0,
                param2=0.0,
                param3=0.0,
            )
        )
    return out


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--items", type=int, default=100, help="items per upload (default 100)")
    p.add_argument("--vehicles", type=int, default=50, help="vehicles uploaded at once (default 50)")
    p.add_argument(
        "--repeats", type=int, default=12, help="single-vehicle uploads timed per side, median reported (default 12)"
    )
    p.add_argument(
        "--rounds",
        type=int,
        default=None,
        help="fresh stub processes the single-vehicle uploads are spread over, the order of ours "
        "and mavsdk alternating (default 4); with --ardupilot, rounds against one SITL, the "
        "order of the clients changing each round (default 6: every order once)",
    )
    p.add_argument("--loss", type=float, default=0.2, help="packet loss rate each way for the lossy runs (default 0.2)")
    p.add_argument("--no-mavsdk", action="store_true", help="skip the mavsdk side-by-side run")
    p.add_argument("--json", metavar="FILE", help="also write the figures as JSON to FILE")
    p.add_argument(
        "--px4",
        action="store_true",
        help="measure a --items upload to PX4 SITL (SIH quad), ours against mavsdk, instead of the stub "
        "(re-runs itself in a private network namespace; exit 4 when PX4 SITL cannot run here)",
    )
    sitl = p.add_argument_group("ArduPilot SITL (--ardupilot)")
    sitl.add_argument(
        "--ardupilot",
        action="store_true",
        help="measure against ArduCopter/ArduRover SITL instead of the stub: uploads by ours, mavsdk "
        "and a MAVProxy-style pymavlink uploader side by side, and the time from `gcs run` to "
        "every vehicle in AUTO (re-runs itself in a private network namespace; exit 4 when "
        "SITL cannot run here; --vehicles and --loss do not apply)",
    )
    sitl.add_argument(
        "--speedup",
        type=float,
        default=1.0,
        metavar="K",
        help="SITL --speedup, and gcs run --time-scale, for every part (default 1: real time)",
    )
    sitl.add_argument("--no-pymavlink", action="store_true", help="skip the pymavlink uploader")
    sitl.add_argument("--no-start", action="store_true", help="skip the gcs run to AUTO measurement")
    sitl.add_argument(
        "--start-scenarios",
        metavar="LIST",
        default=None,
        help="gcs run to AUTO with SITL just started (cold), with it already holding a position "
        "estimate (warm), or both (default cold,warm)",
    )


async def _ours_single(
    port: int,
    items: list[MissionItem],
    repeats: int,
    timeouts: ProtocolTimeouts | None,
    verify: bool,
    warm_up: bool = False,
) -> tuple[list[float], bool]:
    times, ok = [], True
    async with open_link(f"udpout://127.0.0.1:{port}", timeouts=timeouts) as link:
        await link.vehicles.wait(1, timeout=20)
        if warm_up:
            await link.mission.upload(1, items)
        for _ in range(repeats):
            t = time.perf_counter()
            await link.mission.upload(1, items)
            times.append(time.perf_counter() - t)
            if verify:
                await link.mission.verify(1, items)
    return times, ok


async def _ours_fleet(
    port: int, n: int, items: list[MissionItem], timeouts: ProtocolTimeouts | None
) -> tuple[float, int]:
    async with open_link(f"udpout://127.0.0.1:{port}", timeouts=timeouts) as link:
        await asyncio.gather(*(link.vehicles.wait(s, timeout=30) for s in range(1, n + 1)))
        t = time.perf_counter()
        results = await asyncio.gather(
            *(link.mission.upload(s, items) for s in range(1, n + 1)), return_exceptions=True
        )
        seconds = time.perf_counter() - t
        checks = await asyncio.gather(*(link.mission.verify(s, items) for s in range(1, n + 1)), return_exceptions=True)
    ok = sum(
        1 for r, c in zip(results, checks, strict=True) if not isinstance(r, Exception) and not isinstance(c, Exception)
    )
    return seconds, ok


def mavsdk_raw_items(items: list[MissionItem]) -> list:
    """Our items as mavsdk's mission_raw takes them (a param not set is 0; exactly one item is current)."""
    from mavsdk.plugins.mission_raw import MissionItem as RawItem

    out = []
    for it in items:
        x, y = it.wire_xy()
        out.append(
            RawItem(
                seq=it.seq,
                frame=it.frame,
                command=it.command,
                current=int(it.seq == 0),
                autocontinue=it.autocontinue,
                param1=it.param1 or 0.0,
                param2=it.param2 or 0.0,
                param3=it.param3 or 0.0,
                param4=it.param4 or 0.0,
                x=x,
                y=y,
                z=it.z,
                mission_type=it.mission_type,
            )
        )
    return out


async def _mavsdk_single(port: int, items: list[MissionItem], repeats: int) -> list[float]:
    """mavsdk's mission_raw against the stub on `port`: one warm-up upload, `repeats` timed."""
    from gcs.bench.clients import upload_mavsdk  # clients imports this module

    url = f"udpout://127.0.0.1:{port}"  # the stub binds the port; mavsdk sends to it
    return await upload_mavsdk(url, items, repeats, connection=url, connect_s=20.0)


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def stub_process(n: int, loss: float = 0.0) -> Iterator[int]:
    """`sitl-stub` with n copters in its own process (so that it does not share our GIL); yields its port."""
    port = _free_port()
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [
            sys.executable,
            "-m",
            "sitl_stub",
            "--link",
            f"udpout://127.0.0.1:{port}",
            "--origin",
            f"{LAT},{LON}",
            "--ready-after",
            "0",
            # the stub obeys only the GCS sysids it is told (ArduPilot's MAV_OPTIONS bit 0): ours and
            # pymavlink's 255, and mavsdk's own 245
            "--gcs-sysid",
            "255",
            "--gcs-sysid",
            "245",
        ]
        for s in range(1, n + 1):
            cmd += ["--vehicle", f"copter:{s}"]
        if loss:
            scenario = Path(tmp) / "loss.yaml"
            scenario.write_text(f"faults:\n  - {{at: 0, vehicle: all, kind: packet_loss, rate: {loss}}}\n")
            cmd += ["--faults", str(scenario)]
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        try:
            yield port
        finally:
            proc.terminate()
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


def measure(args: argparse.Namespace) -> Figures:
    """Run every part of the benchmark, each against a fresh stub process."""
    items = make_items(args.items)
    rounds = max(1, min(args.rounds, args.repeats))
    fig = Figures(items=args.items, repeats=args.repeats, rounds=rounds)
    lossy = ProtocolTimeouts(retries=20)
    mavsdk_ok = not args.no_mavsdk
    for r in range(rounds):
        n = args.repeats // rounds + (r < args.repeats % rounds)
        ours: list[float] = []
        theirs: list[float] = []
        with stub_process(1) as port:
            for side in ("ours", "mavsdk") if r % 2 == 0 else ("mavsdk", "ours"):
                if side == "ours":
                    ours, _ = asyncio.run(_ours_single(port, items, n, None, verify=True, warm_up=True))
                    continue
                if not mavsdk_ok:
                    continue
                try:
                    theirs = asyncio.run(_mavsdk_single(port, items, n))
                except Exception as e:  # mavsdk is a peer we measure, not part of the GCS: report and go on
                    fig.notes.append(f"mavsdk run failed: {type(e).__name__}: {str(e)[:200]}")
                    mavsdk_ok = False
        fig.one_100_s += ours
        fig.mavsdk_100_s += theirs
        if ours and theirs:
            fig.round_ratios.append(statistics.median(ours) / statistics.median(theirs))
    if not mavsdk_ok:
        fig.mavsdk_100_s, fig.round_ratios = [], []
    with stub_process(1, loss=args.loss) as port:
        times, _ = asyncio.run(_ours_single(port, items, 1, lossy, verify=True))
        fig.lossy_one_100_s, fig.lossy_one_verified = times[0], True
    with stub_process(args.vehicles) as port:
        fig.fleet_50_s, fig.fleet_50_verified = asyncio.run(_ours_fleet(port, args.vehicles, items, None))
    with stub_process(args.vehicles, loss=args.loss) as port:
        fig.lossy_fleet_50_s, fig.lossy_fleet_50_verified = asyncio.run(_ours_fleet(port, args.vehicles, items, lossy))
    return fig


def report(fig: Figures, args: argparse.Namespace) -> list[str]:
    ours = statistics.median(fig.one_100_s)
    lines = [
        f"gcs bench link: {fig.items} items, UDP on 127.0.0.1, sitl-stub vehicles in their own process",
        f"  one vehicle, {fig.items} items:        median {ours * 1000:7.1f} ms over {fig.repeats} "
        f"(min {min(fig.one_100_s) * 1000:.1f}, max {max(fig.one_100_s) * 1000:.1f})  target < {TARGETS['one_100_s']} s",
    ]
    if fig.mavsdk_100_s:
        theirs = statistics.median(fig.mavsdk_100_s)
        per_round = ", ".join(f"{r:.2f}" for r in fig.round_ratios)
        lines.append(
            f"  mavsdk, same items, same vehicle:  median {theirs * 1000:7.1f} ms over {fig.repeats}; "
            f"ours/mavsdk = {ours / theirs:.2f}  target <= {TARGETS['ratio_vs_mavsdk']}"
            f"  ({fig.rounds} rounds: {per_round})"
        )
    lines.append(
        f"  {args.vehicles} vehicles at once:            {fig.fleet_50_s:7.2f} s, "
        f"{fig.fleet_50_verified}/{args.vehicles} verified  target < {TARGETS['fleet_50_s']} s"
    )
    lines.append(
        f"  {args.loss:.0%} loss, one vehicle:            {fig.lossy_one_100_s:7.2f} s, "
        f"verified {'yes' if fig.lossy_one_verified else 'NO'}"
    )
    lines.append(
        f"  {args.loss:.0%} loss, {args.vehicles} vehicles at once:   {fig.lossy_fleet_50_s:7.2f} s, "
        f"{fig.lossy_fleet_50_verified}/{args.vehicles} verified"
    )
    lines += [f"  note: {n}" for n in fig.notes]
    return lines


def run(args: argparse.Namespace) -> int:
    if args.ardupilot:
        from gcs.bench import ardupilot

        return ardupilot.run(args)
    if args.px4:
        from gcs.bench import px4

        return px4.run(args)
    if args.rounds is None:
        args.rounds = 4
    fig = measure(args)
    for line in report(fig, args):
        print(line, flush=True)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(asdict(fig), f, indent=2)
    complete = fig.fleet_50_verified == args.vehicles and fig.lossy_fleet_50_verified == args.vehicles
    return 0 if complete and fig.lossy_one_verified else 1
