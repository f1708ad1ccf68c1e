"""`gcs bench link --ardupilot`: the link against real ArduPilot SITL, in a private network namespace.

Two measurements, each against its own SITL processes:

1. 100 mission items uploaded to one ArduCopter SITL by three clients side by side: ours
   (`open_link` + `Link.upload`), mavsdk's `mission_raw`, and a pymavlink uploader done the way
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
import contextlib
import json
import os
import queue
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

from gcs.bench.link import LAT, LON, make_items
from gcs.sitl import (
    BASE_PORT,
    SitlError,
    SitlFleet,
    SitlVehicle,
    enter_reexec_namespace,
    find_sitl,
    only_loopback,
    reexec_in_private_netns,
    sitl_unavailable,
    vehicles_for,
)
from missions.errors import ElaiaError
from vehicles.firmware import ARDUPILOT
from vehicles.items import MissionItem
from vehicles.link import Received, open_link

EXIT_UNAVAILABLE = 4  # no SITL here (no binaries, no private network namespace)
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
SYSID = 1
GCS_SYSID = 255  # ours, and pymavlink's source system (as MAVProxy's); mavsdk uses its own (245)
CONNECT_S = 30.0  # wall seconds for a client to hear the vehicle
UPLOAD_S = 20.0  # wall seconds for one pymavlink upload to end

_BOOT_STATES = frozenset({0, 1, 2})  # MAV_STATE_UNINIT, BOOT, CALIBRATING

# the start-to-AUTO mission: one copter, one rover, a task each (SITL instances 0 and 1)
START_MISSION = """\
mission: sitl-start
origin: {{lat: -35.363262, lon: 149.165237, alt: 584}}
map:
  points: {{base: [0, 0], north: [0, 60], east: [50, 0]}}
  roads: [[base, east]]
vehicles:
  a: {{kind: copter, sysid: 1, link: "tcp://127.0.0.1:{p0}", start: base, speed: 5, services: {{fly: 1}}}}
  r: {{kind: rover, sysid: 2, link: "tcp://127.0.0.1:{p1}", start: base, speed: 2, services: {{drive: 1}}}}
tasks:
  look: {{at: north, recipes: [{{name: look, needs: {{fly: 1}}, duration: [10, 10]}}]}}
  mark: {{at: east, recipes: [{{name: mark, needs: {{drive: 1}}, duration: [10, 10]}}]}}
"""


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
class VehicleStart:
    """One vehicle of a `gcs run`: wall seconds from the process start to each step (None: not seen)."""

    vehicle: str
    kind: str
    at: dict[str, float | None] = field(default_factory=dict)
    upload_tries: int = 0  # MISSION_COUNTs sent before one was accepted
    arm_attempts: int = 0


@dataclass
class StartRun:
    scenario: str  # cold | warm
    speedup: float
    planning_s: float | None = None  # the same mission solved in the bench process (gcs run does it once more)
    plan_record_s: float | None = None  # the run's `plan` record on stdout
    links_open_s: float | None = None  # first frame in the run's tlogs: interpreter, imports and planning before
    all_auto_armed_s: float | None = None
    all_started_s: float | None = None
    vehicles: list[VehicleStart] = field(default_factory=list)
    error: str | None = None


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


def ardupilot_items(n: int) -> list[MissionItem]:
    """The stub benchmark's survey with every param finite (ArduPilot refuses a NaN param1..3; a NaN
    yaw it would take, but mavsdk and pymavlink are given the same finite items)."""
    return [
        replace(it, param1=it.param1 or 0.0, param2=it.param2 or 0.0, param3=it.param3 or 0.0, param4=it.param4 or 0.0)
        for it in make_items(n)
    ]


# -- the three uploaders -------------------------------------------------------------------------------


async def _ours(url: str, items: list[MissionItem], n: int) -> list[float]:
    """Our link: one warm-up upload, n timed, then one verify (untimed; VerifyFailed if it differs)."""
    async with open_link(url) as link:
        await link.wait_ready(SYSID, timeout=CONNECT_S)
        await link.upload(SYSID, items)
        times = []
        for _ in range(n):
            t = time.perf_counter()
            await link.upload(SYSID, items)
            times.append(time.perf_counter() - t)
        await link.verify(SYSID, items)
    return times


async def _verify(url: str, items: list[MissionItem]) -> None:
    async with open_link(url) as link:
        await link.wait_ready(SYSID, timeout=CONNECT_S)
        await link.verify(SYSID, items)


def _quiet_mavsdk() -> None:
    """mavsdk's C++ core logs every connection and STATUSTEXT to the console; keep its warnings only."""
    from mavsdk.logging import LogLevel, log_subscribe

    log_subscribe(lambda level, message, file, line: level < LogLevel.WARN)


class ClientError(Exception):
    """A peer client (mavsdk, pymavlink) failed: reported in the figures, the benchmark goes on."""


async def _mavsdk(url: str, items: list[MissionItem], n: int, *, connection: str | None = None) -> list[float]:
    """mavsdk's mission_raw: one warm-up upload, n timed; `connection` a mavsdk URL (default: TCP to `url`)."""
    from mavsdk import ComponentType, Configuration
    from mavsdk.asyncio import Mavsdk
    from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync
    from mavsdk.plugins.mission_raw import MissionItem as RawItem

    raw_items = []
    for it in items:
        x, y = it.wire_xy()
        # mavsdk insists that exactly one item is current
        raw_items.append(
            RawItem(
                seq=it.seq,
                frame=it.frame,
                command=it.command,
                current=int(it.seq == 0),
                autocontinue=it.autocontinue,
                param1=it.param1,
                param2=it.param2,
                param3=it.param3,
                param4=it.param4,
                x=x,
                y=y,
                z=it.z,
                mission_type=it.mission_type,
            )
        )
    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    try:
        # mavsdk's TCP client (tcp:// is deprecated)
        connection = connection or f"tcpout://{url.split('://', 1)[1]}"
        await sdk.add_any_connection(connection)
        system = await sdk.first_autopilot(timeout_s=CONNECT_S)
        if system is None:
            raise ClientError(f"mavsdk heard no autopilot on {connection}")
        raw = MissionRawAsync(system)
        await raw.upload_mission(raw_items)
        times = []
        for _ in range(n):
            t = time.perf_counter()
            await raw.upload_mission(raw_items)
            times.append(time.perf_counter() - t)
        return times
    finally:
        sdk.destroy()


def _pymavlink(port: int, items: list[MissionItem], n: int) -> list[float]:
    """MAVProxy's way: a MAVWPLoader holding the items, MISSION_COUNT, each request answered with
    `wploader.wp(seq)` (MISSION_ITEM_INT, as `wp_use_mission_int` sends them), then MISSION_ACK."""
    from pymavlink import mavutil, mavwp

    conn = mavutil.mavlink_connection(
        f"tcp:127.0.0.1:{port}", source_system=GCS_SYSID, source_component=mavutil.mavlink.MAV_COMP_ID_MISSIONPLANNER
    )
    try:
        if conn.wait_heartbeat(timeout=CONNECT_S) is None:
            raise ClientError(f"pymavlink heard no heartbeat on tcp:127.0.0.1:{port}")
        ts, tc = conn.target_system, conn.target_component
        loader = mavwp.MAVWPLoader(target_system=ts, target_component=tc)
        for it in items:
            # our items' own MISSION_ITEM_INT (MAVProxy converts a MISSION_ITEM with int(x * 1e7), which
            # truncates: 1.4747° goes as 14746999, so its items would not be the same as the others')
            loader.add(it.to_wire(ts, tc))

        def upload() -> float:
            t = time.perf_counter()
            conn.mav.mission_count_send(ts, tc, loader.count(), mission_type=0)
            deadline = t + UPLOAD_S
            while True:
                left = deadline - time.perf_counter()
                msg = conn.recv_match(
                    type=["MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"],
                    blocking=True,
                    timeout=max(left, 0.001),
                )
                if msg is None:
                    raise ClientError(f"pymavlink upload: no MISSION_ACK within {UPLOAD_S:g} s")
                if msg.get_srcSystem() != ts or msg.target_system != GCS_SYSID or msg.mission_type != 0:
                    continue
                if msg.get_type() == "MISSION_ACK":
                    if msg.type != mavutil.mavlink.MAV_MISSION_ACCEPTED:
                        result = mavutil.mavlink.enums["MAV_MISSION_RESULT"][msg.type].name
                        raise ClientError(f"pymavlink upload refused: {result}")
                    return time.perf_counter() - t
                if msg.seq < loader.count():
                    wp = loader.wp(msg.seq)
                    wp.target_system, wp.target_component = ts, tc
                    conn.mav.send(wp)

        upload()
        return [upload() for _ in range(n)]
    finally:
        conn.close()


# -- part 1: uploads -------------------------------------------------------------------------------


def _boot(url: str, items: list[MissionItem]) -> None:
    """Until SITL is booted and takes missions (our link waits through BOOT and NO_SPACE); it also asks
    for the few telemetry streams the GCS needs, which SITL keeps on the port for every later client."""

    async def go() -> None:
        async with open_link(url) as link:
            await link.wait_ready(SYSID, timeout=60.0)
            await link.upload(SYSID, items)

    asyncio.run(go())


def _error(e: BaseException) -> str:
    # a mavsdk error's text carries every item it was given: keep its head
    return f"{type(e).__name__}: {str(e).split('; params:')[0][:200]}"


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
                        rnd.seconds[client] = asyncio.run(_ours(vehicle.url, items, fig.per_round))
                    elif client == "mavsdk":
                        rnd.seconds[client] = asyncio.run(_mavsdk(vehicle.url, items, fig.per_round))
                    else:
                        rnd.seconds[client] = _pymavlink(vehicle.port, items, fig.per_round)
                    if client != "ours":
                        asyncio.run(_verify(vehicle.url, items))
                    rnd.verified[client] = True
                except Exception as e:  # a client's failure (ours too) is a figure of the run, not a crash
                    rnd.verified[client] = False
                    rnd.errors[client] = _error(e)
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


def _tlog_steps(path: Path, start_wall: float, vs: VehicleStart, sysid: int) -> float | None:
    """Fill `vs.at` from a link's tlog (frames both ways, wall-stamped): the vehicle's frames, and the GCS's
    to it; the time of the first frame."""
    from pymavlink import mavutil

    auto = ARDUPILOT.mode_number(vs.kind, "AUTO")
    at = vs.at
    first = None

    def mark(key: str, t: float) -> None:
        if at.get(key) is None:
            at[key] = round(t - start_wall, 3)

    log = mavutil.mavlink_connection(str(path), dialect="ardupilotmega")
    try:
        while (msg := log.recv_match()) is not None:
            kind, t, src = msg.get_type(), msg._timestamp, msg.get_srcSystem()
            first = t if first is None else first
            if kind == "BAD_DATA":
                continue
            if src == GCS_SYSID:
                if getattr(msg, "target_system", sysid) != sysid:
                    continue
                if kind == "MISSION_COUNT" and at.get("upload_done") is None:
                    mark("upload_start", t)
                    vs.upload_tries += 1
                elif kind == "MISSION_REQUEST_LIST":
                    mark("verify_start", t)
                elif kind == "MISSION_ACK" and at.get("verify_start") is not None:
                    mark("verify_done", t)
                elif kind in ("SET_MODE", "COMMAND_LONG") and (kind == "SET_MODE" or msg.command == 176):
                    mark("first_mode", t)
                elif kind == "COMMAND_LONG" and msg.command == 400 and msg.param1 == 1 and at.get("armed") is None:
                    mark("arm_first", t)
                    vs.arm_attempts += 1
                elif kind == "COMMAND_LONG" and msg.command == 300:
                    mark("mission_start", t)
                continue
            if src != sysid:
                continue
            if kind == "HEARTBEAT" and msg.get_srcComponent() == 1:
                mark("heartbeat", t)
                if msg.system_status not in _BOOT_STATES:
                    mark("ready", t)
                if msg.custom_mode == auto and msg.base_mode & 128:
                    mark("auto_armed", t)
            elif kind == "MISSION_ACK" and at.get("upload_start") is not None and msg.type == 0:
                mark("upload_done", t)
            elif kind == "COMMAND_ACK" and msg.command == 400 and msg.result == 0:
                mark("armed", t)
            elif kind == "STATUSTEXT" and "is using GPS" in msg.text:
                mark("position_estimate", t)
    finally:
        log.close()
    return first


def _lines(stream) -> queue.Queue:
    q: queue.Queue = queue.Queue()

    def pump() -> None:
        for line in stream:
            q.put(line)
        q.put(None)

    threading.Thread(target=pump, name="gcs-run-stdout", daemon=True).start()
    return q


async def _wait_position(vehicles: Sequence[SitlVehicle], timeout: float) -> None:
    """Until every vehicle says its EKF uses GPS (it can arm then), each on its own link."""

    async def one(v: SitlVehicle) -> None:
        async with open_link(v.url) as link:
            events = link.events()
            await link.wait_ready(v.sysid, timeout=timeout)
            async with contextlib.aclosing(events):
                async for ev in events:
                    if (
                        isinstance(ev, Received)
                        and ev.sysid == v.sysid
                        and ev.msg.get_type() == "STATUSTEXT"
                        and "is using GPS" in ev.msg.text
                    ):
                        return

    await asyncio.wait_for(asyncio.gather(*(one(v) for v in vehicles)), timeout)


def measure_start(scenario: str, speedup: float, *, planning: bool = True) -> StartRun:
    from missions.loader import load_mission
    from missions.planner import PlannerConfig, plan

    out = StartRun(scenario=scenario, speedup=speedup)
    with tempfile.TemporaryDirectory(prefix="elaia-bench-start-") as tmp:
        path = Path(tmp) / "start.yaml"
        path.write_text(START_MISSION.format(p0=BASE_PORT, p1=BASE_PORT + 10), encoding="utf-8")
        mission = load_mission(path)
        vehicles = vehicles_for(mission)
        if [v.url for v in vehicles] != [v.link for v in mission.vehicles.values()]:
            raise SitlError("the start mission's links are not its SITL instances' ports")
        if planning:
            t = time.perf_counter()
            plan(mission, PlannerConfig(time_limit=10.0, workers=2, seed=0))
            out.planning_s = round(time.perf_counter() - t, 3)
        deadline_s = 30.0 + 120.0 / speedup  # arming waits for the EKF: tens of simulated seconds
        with SitlFleet(vehicles, speedup=speedup) as _fleet:
            if scenario == "warm":
                asyncio.run(_wait_position(vehicles, deadline_s))
                time.sleep(1.0)  # the arming checks see the estimate a moment after the EKF says so
            tlogs = Path(tmp) / "tlog"
            tlogs.mkdir()
            cmd = [
                sys.executable,
                "-m",
                "gcs.cli",
                "run",
                str(path),
                "--time-scale",
                f"{speedup:g}",
                "--quiet",
                "--tlog",
                str(tlogs),
                "--journal",
                str(Path(tmp) / "start.journal.sqlite"),
                "--max-seconds",
                f"{deadline_s + 30:g}",
            ]
            err = open(Path(tmp) / "stderr.txt", "w+", encoding="utf-8")  # noqa: SIM115 (closed below)
            start_wall = time.time()
            proc = subprocess.Popen(
                cmd, stdout=subprocess.PIPE, stderr=err, stdin=subprocess.DEVNULL, text=True, cwd=tmp
            )
            try:
                _follow(proc, out, mission, start_wall, deadline_s, speedup)
            finally:
                if proc.poll() is None:
                    proc.send_signal(signal.SIGINT)  # the run closes its links and tlogs
                    try:
                        proc.wait(timeout=15)
                    except subprocess.TimeoutExpired:
                        proc.kill()
                        proc.wait()
                err.seek(0)
                tail = err.read()[-600:]
                err.close()
            firsts = []
            for vs in out.vehicles:
                for tlog in sorted(tlogs.glob("*.tlog")):  # one a link
                    first = _tlog_steps(tlog, start_wall, vs, mission.vehicles[vs.vehicle].sysid)
                    if first is not None:
                        firsts.append(first)
            if firsts:
                out.links_open_s = round(min(firsts) - start_wall, 3)
            autos = [vs.at.get("auto_armed") for vs in out.vehicles]
            if all(a is not None for a in autos):
                out.all_auto_armed_s = max(autos)
            elif out.error is None:
                out.error = "not every vehicle showed AUTO and armed in its heartbeat"
            if out.error is not None and tail.strip():
                out.error += f"; gcs run said: {tail.strip()}"
    return out


def _follow(
    proc: subprocess.Popen, out: StartRun, mission, start_wall: float, deadline_s: float, speedup: float
) -> None:
    """Read the run's JSON lines until every vehicle has started (then two heartbeats more)."""
    out.vehicles = [VehicleStart(vehicle=n, kind=v.kind) for n, v in mission.vehicles.items()]
    by_name = {vs.vehicle: vs for vs in out.vehicles}
    lines = _lines(proc.stdout)
    deadline = time.monotonic() + deadline_s
    while time.monotonic() < deadline:
        try:
            line = lines.get(timeout=0.2)
        except queue.Empty:
            continue
        now = round(time.time() - start_wall, 3)
        if line is None:
            out.error = f"gcs run ended (exit {proc.wait()}) before every vehicle started"
            return
        try:
            record = json.loads(line)
        except json.JSONDecodeError:
            continue
        kind, name = record.get("type"), record.get("vehicle")
        if kind == "plan" and out.plan_record_s is None:
            out.plan_record_s = now
        elif kind == "upload" and name in by_name:
            by_name[name].at["upload_record"] = now
            if not record.get("ok"):
                out.error = f"{name}: upload failed: {record.get('error')}"
        elif kind == "started" and name in by_name:
            by_name[name].at["started"] = now
            if all(vs.at.get("started") is not None for vs in out.vehicles):
                out.all_started_s = now
                # a rover's arming shows in its next heartbeat (1 Hz of simulated time)
                time.sleep(2.0 / speedup + 0.3)
                return
    out.error = f"not every vehicle started within {deadline_s:g} s"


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
    for s in fig.start:
        lines.append(
            f"  gcs run to AUTO and armed ({s.scenario}, --speedup/--time-scale {s.speedup:g}): "
            + (f"{s.all_auto_armed_s:.2f} s" if s.all_auto_armed_s is not None else "NOT REACHED")
            + (f"  [{s.error}]" if s.error else "")
        )
        lines.append(
            f"    links open {s.links_open_s} s (interpreter, imports, planning; planning alone "
            f"{s.planning_s} s), plan record {s.plan_record_s} s, all started {s.all_started_s} s"
        )
        for vs in s.vehicles:
            lines.append(f"    {vs.vehicle} ({vs.kind}): " + _steps(vs))
    lines += [f"  note: {n}" for n in fig.notes]
    return lines


def _steps(vs: VehicleStart) -> str:
    a = vs.at

    def span(x: str, y: str) -> str:
        return f"{a[y] - a[x]:.2f}" if a.get(x) is not None and a.get(y) is not None else "-"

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
    if not enter_reexec_namespace():
        why = sitl_unavailable()
        if why is not None:
            print(f"gcs bench link --ardupilot: ArduPilot SITL is unavailable here: {why}", file=sys.stderr)
            return EXIT_UNAVAILABLE
        return reexec_in_private_netns(_argv(args))
    if find_sitl() is None or not only_loopback():
        print("gcs bench link --ardupilot: no SITL binaries, or not in a private network namespace", file=sys.stderr)
        return EXIT_UNAVAILABLE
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
    try:
        if "mavsdk" in clients:
            _quiet_mavsdk()
        measure_uploads(fig, clients, progress=say)
        if not args.no_start:
            for scenario in (args.start_scenarios or "cold,warm").split(","):
                say(f"  gcs run to AUTO ({scenario}) …")
                fig.start.append(measure_start(scenario.strip(), args.speedup))
    except (SitlError, ElaiaError) as e:
        print(f"gcs bench link --ardupilot: {e.title}: {e}", file=sys.stderr)
        return 1
    fig.load_after = list(os.getloadavg())
    for line in report(fig):
        print(line, flush=True)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump({**asdict(fig), "all_verified": fig.all_verified, "all_started": fig.all_started}, f, indent=2)
    return 0 if fig.all_verified and fig.all_started else 1
