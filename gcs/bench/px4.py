"""`gcs bench link --px4`: a 100-item mission upload to PX4 SITL (SIH quad), ours against mavsdk's
`mission_raw`, in the same run, in a private network namespace.

One PX4 instance for every round; each round connects each client afresh on udpin://127.0.0.1:14550 (where
PX4 sends; the two take turns on the port), gives it one untimed warm-up upload, then times `--repeats /
--rounds` uploads; the order of the two changes every round. Every client's upload is read back and verified
by our link once a round, untimed. Ours is given the plan's home as item 0, which PX4 is not sent (PX4's item 0
is the first item), so both put the same `--items` items on the wire.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import statistics
import sys
from dataclasses import dataclass, field

from gcs.bench.clients import ClientError, upload_mavsdk, upload_ours, verify_upload
from gcs.bench.sitl_bench import measure_and_report, outside_netns
from gcs.px4_sitl import GCS_URL, Px4Fleet, Px4Vehicle, find_px4, px4_unavailable
from missions.errors import ElaiaError
from vehicles.items import MissionItem

SIH_HOME = (47.397742, 8.545594)
CLIENTS = ("ours", "mavsdk")


@dataclass(kw_only=True)
class Px4Figures:
    items: int
    rounds: int
    per_round: int
    seconds: dict[str, list[float]] = field(default_factory=dict)
    verified: dict[str, int] = field(default_factory=dict)
    errors: list[str] = field(default_factory=list)
    load_before: list[float] = field(default_factory=list)
    load_after: list[float] = field(default_factory=list)

    @property
    def all_verified(self) -> bool:
        return not self.errors and all(v == self.rounds for v in self.verified.values())


def px4_items(n: int) -> list[MissionItem]:
    """The plan's home, then `n` items of a survey near SIH's home: waypoints and, every tenth, a timed loiter."""
    lat, lon = SIH_HOME
    out = [MissionItem(seq=0, command=16, frame=0, x=lat, y=lon, z=0.0)]
    for i in range(1, n + 1):
        out.append(
            MissionItem(
                seq=i,
                command=19 if i % 10 == 0 else 16,
                frame=3,
                x=lat + (i // 10) * 1e-4,
                y=lon + (i % 10) * 1e-4,
                z=30.0,
                param1=5.0 if i % 10 == 0 else 0.0,
                param2=0.0,
                param3=0.0,
                param4=0.0,
            )
        )
    return out


async def _mavsdk_px4(items: list[MissionItem], n: int) -> list[float]:
    """mavsdk is given what PX4 is sent: the items but the plan's home, numbered from 0."""
    wire = [it.with_seq(it.seq - 1) for it in items[1:]]
    return await upload_mavsdk(GCS_URL, wire, n, connection=GCS_URL)


def measure(fig: Px4Figures, clients: list[str], say) -> None:
    items = px4_items(fig.items)
    with Px4Fleet([Px4Vehicle(name="q", kind="copter", instance=0)], seconds=900):
        for r in range(fig.rounds):
            order = clients if r % 2 == 0 else clients[::-1]
            for c in order:
                say(f"  round {r + 1}/{fig.rounds}: {c} …")
                try:
                    if c == "ours":
                        times = asyncio.run(upload_ours(GCS_URL, items, fig.per_round))
                    else:
                        times = asyncio.run(_mavsdk_px4(items, fig.per_round))
                        asyncio.run(verify_upload(GCS_URL, items))
                except (ClientError, ElaiaError, RuntimeError) as e:
                    fig.errors.append(f"{c}, round {r + 1}: {type(e).__name__}: {e}")
                    continue
                fig.seconds.setdefault(c, []).extend(times)
                fig.verified[c] = fig.verified.get(c, 0) + 1


def report(fig: Px4Figures) -> list[str]:
    lines = [
        f"PX4 SITL (SIH quad), {fig.items} items on the wire, {fig.rounds} rounds × {fig.per_round} timed "
        "uploads per client (each client connected afresh every round, one warm-up upload untimed)"
    ]
    med = {}
    for c, xs in fig.seconds.items():
        med[c] = statistics.median(xs)
        lines.append(
            f"  {c:<7} median {med[c] * 1000:7.1f} ms  min {min(xs) * 1000:7.1f}  max {max(xs) * 1000:7.1f}"
            f"  ({len(xs)} uploads, verified {fig.verified.get(c, 0)}/{fig.rounds} rounds)"
        )
    if "ours" in med and "mavsdk" in med:
        lines.append(f"  ours / mavsdk (median): {med['ours'] / med['mavsdk']:.2f}")
    lines.append(f"  load average before {fig.load_before[0]:.2f}, after {fig.load_after[0]:.2f} (1 min)")
    lines += [f"  error: {e}" for e in fig.errors]
    return lines


def _argv(args: argparse.Namespace) -> list[str]:
    argv = ["bench", "link", "--px4", "--items", str(args.items), "--repeats", str(args.repeats)]
    if args.rounds is not None:
        argv += ["--rounds", str(args.rounds)]
    if args.no_mavsdk:
        argv.append("--no-mavsdk")
    if args.json:
        argv += ["--json", os.path.abspath(args.json)]
    return argv


def run(args: argparse.Namespace) -> int:
    """`gcs bench link --px4`: re-exec in a private network namespace if need be, then measure."""
    title = "gcs bench link --px4"
    refused = outside_netns(title, "PX4 SITL", px4_unavailable, find_px4, "no PX4 SITL", lambda: _argv(args))
    if refused is not None:
        return refused
    clients = [c for c in CLIENTS if not (c == "mavsdk" and args.no_mavsdk)]
    rounds = max(1, min(args.rounds if args.rounds is not None else 4, args.repeats))
    fig = Px4Figures(
        items=args.items,
        rounds=rounds,
        per_round=max(1, args.repeats // rounds),
        load_before=list(os.getloadavg()),
    )
    say = lambda line: print(line, file=sys.stderr, flush=True)  # noqa: E731
    return measure_and_report(
        title,
        fig,
        clients,
        lambda: measure(fig, clients, say),
        report,
        args.json,
        lambda: {"all_verified": fig.all_verified},
    )
