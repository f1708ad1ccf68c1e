"""`gcs bench link --ardupilot`: the link against real ArduPilot SITL, in a private network namespace.

Two measurements, each against its own SITL processes:

1. 100 mission items uploaded to one ArduCopter SITL by three clients side by side: ours
   (`open_link` + `link.mission.upload`), mavsdk's `mission_raw`, and a pymavlink uploader done the way
   MAVProxy's `wp` module does it (MISSION_COUNT, answer each MISSION_REQUEST/_INT with the item from
   a `mavwp.MAVWPLoader`, wait for MISSION_ACK; written here, MAVProxy is not imported). One SITL for
   every round; each round connects each client afresh (SITL's SERIAL0 takes one TCP client at a
   time), gives it one untimed warm-up upload and then times its uploads; the order of the clients
   changes every round (all six orders in turn). Every client's upload is read back and verified by
   our link once a round, untimed (mavsdk's and pymavlink's after their connection is closed).
2. The time from `gcs run` starting to every vehicle of a copter + rover mission showing AUTO and
   armed in its heartbeat, read from the run's tlog, with the steps in between (the run's own
   `started` records, upload, verify, arming, modes). "cold": the SITL processes start with the run,
   as vehicles switched on as the GCS starts; "warm": they already have a position estimate.

SITL runs `--speedup K` (default 1: the autopilot's loop in real time, as on a vehicle; the uploads
are paced by it) and `gcs run` gets `--time-scale K`.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import statistics
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from gcs.bench.clients import (
    CONNECT_S,
    SYSID,
    ardupilot_items,
    client_error,
    upload_mavsdk,
    upload_ours,
    upload_pymavlink,
    verify_upload,
)
from gcs.bench.link import LAT, LON
from gcs.bench.sitl_bench import measure_and_report, outside_netns
from gcs.bench.start_timing import StartRun, VehicleStart, measure_start
from gcs.sitl import SitlFleet, SitlVehicle, find_sitl, sitl_unavailable
from vehicles.items import MissionItem
from vehicles.link import MissionRejected, open_link

CLIENTS = ("ours", "mavsdk", "pymavlink")
# every order of the three in turn; the first three put each client first, second and third once
ORDERS = (
    ("ours", "mavsdk", "pymavlink"),
    ("mavsdk", "pymavlink", "ours"),
    ("pymavlink", "ours", "mavsdk"),
    ("ours", "pymavlink", "mavsdk"),
    ("pymavlink", "mavsdk", "ours"),
    ("mavsdk", "ours", "pymavlink"),
)


# -- figures ----------------------------------------------------------------------------------------


@dataclass
class Round:
    """One round: the clients in `order`, each on a fresh connection to the same SITL."""

    order: list[str]
    seconds: dict[str, list[float]] = field(default_factory=dict)  # client -> timed uploads
    verified: dict[str, bool] = field(default_factory=dict)  # client -> its upload read back as sent
    errors: dict[str, str] = field(default_factory=dict)
    ratio_vs_mavsdk: float | None = None  # median ours / median mavsdk in this round
    ratio_vs_pymavlink: float | None = None


@dataclass
class Spread:
    n: int
    median: float
    q1: float
    q3: float
    min: float
    max: float


@dataclass
class ArduPilotFigures:
    items: int
    speedup: float
    rounds: int
    per_round: int
    sitl: str = "ArduCopter 4.7 SITL, TCP 127.0.0.1:5760, private network namespace"
    load_before: list[float] = field(default_factory=list)
    load_after: list[float] = field(default_factory=list)
    seconds: dict[str, list[float]] = field(default_factory=dict)  # client -> every timed upload
    spread: dict[str, Spread] = field(default_factory=dict)
    verified: dict[str, str] = field(default_factory=dict)  # client -> "k/n rounds"
    ratio_vs_mavsdk: float | None = None
    ratio_vs_pymavlink: float | None = None
    round_details: list[Round] = field(default_factory=list)
    start: list[StartRun] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    @property
    def all_verified(self) -> bool:
        return all(all(r.verified.values()) and not r.errors for r in self.round_details)

    @property
    def all_started(self) -> bool:
        return all(s.error is None and s.all_auto_armed_s is not None for s in self.start)


def _spread(xs: Sequence[float]) -> Spread:
    q = statistics.quantiles(xs, n=4, method="inclusive") if len(xs) > 1 else [xs[0]] * 3
    return Spread(n=len(xs), median=statistics.median(xs), q1=q[0], q3=q[2], min=min(xs), max=max(xs))


def _ratio(a: Sequence[float] | None, b: Sequence[float] | None) -> float | None:
    return statistics.median(a) / statistics.median(b) if a and b else None


# -- the three uploaders -------------------------------------------------------------------------------


# -- part 1: uploads -------------------------------------------------------------------------------


def _boot(url: str, items: list[MissionItem]) -> None:
    """Until SITL is booted and takes missions (our link waits through BOOT and NO_SPACE); it also asks
    for the few telemetry streams the GCS needs, which SITL keeps on the port for every later client."""

    async def go() -> None:
        async with open_link(url) as link:
            await link.vehicles.wait_ready(SYSID, timeout=60.0)
            await link.mission.upload(SYSID, items)

    asyncio.run(go())


STALE_S = 30.0  # wall seconds to wait for SITL to take uploads again after a client failed mid-transfer


async def _until_uploads_taken(url: str, items: list[MissionItem]) -> float | None:
    """After a client failed mid-upload, ArduPilot keeps its transfer with that client open and refuses
    every other one (MAV_MISSION_DENIED) until it times out: upload with our link until it is taken, so
    the next client does not inherit the failure. The seconds it took, None if still refused at STALE_S."""
    start = time.monotonic()
    async with open_link(url) as link:
        await link.vehicles.wait_ready(SYSID, timeout=CONNECT_S)
        while time.monotonic() - start < STALE_S:
            try:
                await link.mission.upload(SYSID, items)
                return time.monotonic() - start
            except MissionRejected as e:
                if e.result != "MAV_MISSION_DENIED":
                    raise
            await asyncio.sleep(0.5)
    return None


def _recover(url: str, items: list[MissionItem]) -> str:
    try:
        waited = asyncio.run(_until_uploads_taken(url, items))
    except Exception as e:  # said in the figures; the next client finds the vehicle as it is
        return f"our upload to get SITL back failed too: {client_error(e)}"
    if waited is None:
        return f"SITL still refused uploads (MAV_MISSION_DENIED) {STALE_S:g} s later"
    return f"SITL took uploads again {waited:.1f} s later"


def measure_uploads(fig: ArduPilotFigures, clients: Sequence[str], *, progress: Callable[[str], None]) -> None:
    items = ardupilot_items(fig.items)
    vehicle = SitlVehicle(name="bench", kind="copter", sysid=SYSID, instance=0, lat=LAT, lon=LON)
    orders = [tuple(c for c in o if c in clients) for o in ORDERS]
    with SitlFleet([vehicle], speedup=fig.speedup) as _fleet:
        _boot(vehicle.url, items)
        for r in range(fig.rounds):
            rnd = Round(order=list(orders[r % len(orders)]))
            for client in rnd.order:
                try:
                    if client == "ours":
                        rnd.seconds[client] = asyncio.run(upload_ours(vehicle.url, items, fig.per_round))
                    elif client == "mavsdk":
                        rnd.seconds[client] = asyncio.run(upload_mavsdk(vehicle.url, items, fig.per_round))
                    else:
                        rnd.seconds[client] = upload_pymavlink(vehicle.port, items, fig.per_round)
                    if client != "ours":
                        asyncio.run(verify_upload(vehicle.url, items))
                    rnd.verified[client] = True
                except Exception as e:  # a client's failure (ours too) is a figure of the run, not a crash
                    rnd.verified[client] = False
                    rnd.errors[client] = client_error(e)
                    fig.notes.append(f"round {r + 1}: after {client} failed, " + _recover(vehicle.url, items))
            rnd.ratio_vs_mavsdk = _ratio(rnd.seconds.get("ours"), rnd.seconds.get("mavsdk"))
            rnd.ratio_vs_pymavlink = _ratio(rnd.seconds.get("ours"), rnd.seconds.get("pymavlink"))
            fig.round_details.append(rnd)
            progress(
                f"  round {r + 1}/{fig.rounds}: "
                + ", ".join(
                    f"{c} {statistics.median(rnd.seconds[c]) * 1000:.0f} ms" if c in rnd.seconds else f"{c} FAILED"
                    for c in rnd.order
                )
            )
    for c in clients:
        xs = [t for rnd in fig.round_details for t in rnd.seconds.get(c, [])]
        if xs:
            fig.seconds[c] = xs
            fig.spread[c] = _spread(xs)
        ok = sum(1 for rnd in fig.round_details if rnd.verified.get(c))
        fig.verified[c] = f"{ok}/{len(fig.round_details)}"
    fig.ratio_vs_mavsdk = _ratio(fig.seconds.get("ours"), fig.seconds.get("mavsdk"))
    fig.ratio_vs_pymavlink = _ratio(fig.seconds.get("ours"), fig.seconds.get("pymavlink"))


# -- part 2: gcs run to AUTO ------------------------------------------------------------------------


# -- the command --------------------------------------------------------------------------------------


def _argv(args: argparse.Namespace) -> list[str]:
    """The command line that re-runs this benchmark (in a private network namespace)."""
    argv = [
        "bench",
        "link",
        "--ardupilot",
        "--items",
        str(args.items),
        "--repeats",
        str(args.repeats),
        "--speedup",
        f"{args.speedup:g}",
    ]
    if args.rounds is not None:
        argv += ["--rounds", str(args.rounds)]
    for flag in ("no_mavsdk", "no_pymavlink", "no_start"):
        if getattr(args, flag, False):
            argv.append("--" + flag.replace("_", "-"))
    if args.start_scenarios:
        argv += ["--start-scenarios", args.start_scenarios]
    if args.json:
        argv += ["--json", os.path.abspath(args.json)]
    return argv


def _ms(x: float) -> str:
    return f"{x * 1000:.1f}"


def report(fig: ArduPilotFigures) -> list[str]:
    lines = [
        f"gcs bench link --ardupilot: {fig.items} items to {fig.sitl}, --speedup {fig.speedup:g}; "
        f"{fig.rounds} rounds x {fig.per_round} timed uploads a client (+1 warm-up), load "
        f"{' '.join(f'{x:.2f}' for x in fig.load_before)}"
    ]
    for c in CLIENTS:
        s = fig.spread.get(c)
        if s is None:
            continue
        lines.append(
            f"  {c:<10} median {_ms(s.median):>7} ms  IQR {_ms(s.q1)}-{_ms(s.q3)}  "
            f"min {_ms(s.min)} max {_ms(s.max)}  (n={s.n}; verified {fig.verified.get(c)} rounds)"
        )
    if fig.ratio_vs_mavsdk is not None:
        per = ", ".join(f"{r.ratio_vs_mavsdk:.2f}" for r in fig.round_details if r.ratio_vs_mavsdk is not None)
        lines.append(f"  ours/mavsdk    = {fig.ratio_vs_mavsdk:.2f}  (rounds: {per})")
    if fig.ratio_vs_pymavlink is not None:
        per = ", ".join(f"{r.ratio_vs_pymavlink:.2f}" for r in fig.round_details if r.ratio_vs_pymavlink is not None)
        lines.append(f"  ours/pymavlink = {fig.ratio_vs_pymavlink:.2f}  (rounds: {per})")
    for i, r in enumerate(fig.round_details, 1):
        cells = [f"{c} {' '.join(_ms(t) for t in r.seconds.get(c, []))}" for c in r.order]
        lines.append(f"    round {i} ({' > '.join(r.order)}): " + "; ".join(cells) + " ms")
        lines += [f"      {c}: {why}" for c, why in r.errors.items()]
    for run in fig.start:
        lines.append(
            f"  gcs run to AUTO and armed ({run.scenario}, --speedup/--time-scale {run.speedup:g}): "
            + (f"{run.all_auto_armed_s:.2f} s" if run.all_auto_armed_s is not None else "NOT REACHED")
            + (f"  [{run.error}]" if run.error else "")
        )
        lines.append(
            f"    links open {run.links_open_s} s (interpreter, imports, planning; planning alone "
            f"{run.planning_s} s), plan record {run.plan_record_s} s, all started {run.all_started_s} s"
        )
        for vs in run.vehicles:
            lines.append(f"    {vs.vehicle} ({vs.kind}): " + _steps(vs))
    lines += [f"  note: {n}" for n in fig.notes]
    return lines


def _steps(vs: VehicleStart) -> str:
    a = vs.at

    def span(x: str, y: str) -> str:
        ax, ay = a.get(x), a.get(y)
        return f"{ay - ax:.2f}" if ax is not None and ay is not None else "-"

    return (
        f"heartbeat {a.get('heartbeat')}  ready {a.get('ready')}  upload {span('upload_start', 'upload_done')} s"
        f" ({vs.upload_tries} tries)  verify {span('verify_start', 'verify_done')} s  first mode {a.get('first_mode')}"
        f"  arm {a.get('arm_first')} -> {a.get('armed')} ({vs.arm_attempts} attempts; position estimate "
        f"{a.get('position_estimate')})  AUTO+armed {a.get('auto_armed')}  started {a.get('started')}"
    )


def run(args: argparse.Namespace) -> int:
    """`gcs bench link --ardupilot`: re-exec in a private network namespace if need be, then measure."""
    if args.speedup <= 0:
        print("gcs bench link --ardupilot: --speedup must be > 0", file=sys.stderr)
        return 2
    title = "gcs bench link --ardupilot"
    refused = outside_netns(
        title, "ArduPilot SITL", sitl_unavailable, find_sitl, "no SITL binaries", lambda: _argv(args)
    )
    if refused is not None:
        return refused
    clients = [c for c in CLIENTS if not getattr(args, f"no_{c}", False)]
    rounds = args.rounds if args.rounds is not None else len(ORDERS)
    rounds = max(1, min(rounds, args.repeats))
    fig = ArduPilotFigures(
        items=args.items,
        speedup=args.speedup,
        rounds=rounds,
        per_round=max(1, args.repeats // rounds),
        load_before=list(os.getloadavg()),
    )
    say = lambda line: print(line, file=sys.stderr, flush=True)  # noqa: E731

    def measure() -> None:
        measure_uploads(fig, clients, progress=say)
        if not args.no_start:
            for scenario in (args.start_scenarios or "cold,warm").split(","):
                say(f"  gcs run to AUTO ({scenario}) …")
                fig.start.append(measure_start(scenario.strip(), args.speedup))

    return measure_and_report(
        title,
        fig,
        clients,
        measure,
        report,
        args.json,
        lambda: {"all_verified": fig.all_verified, "all_started": fig.all_started},
    )
