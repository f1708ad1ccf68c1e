"""`gcs run`'s start against real ArduPilot SITL, timed: from the process start to every vehicle AUTO and
armed, read from the run's tlog, with the steps in between (part 2 of `gcs bench link --ardupilot`)."""

from __future__ import annotations

import asyncio
import contextlib
import json
import queue
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from gcs.bench.clients import GCS_SYSID
from gcs.netns import SitlError
from gcs.sitl import BASE_PORT, SitlFleet, SitlVehicle, vehicles_for
from vehicles.firmware import ARDUPILOT
from vehicles.link import Received, open_link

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

_BOOT_STATES = frozenset({0, 1, 2})  # MAV_STATE_UNINIT, BOOT, CALIBRATING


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
            await link.vehicles.wait_ready(v.sysid, timeout=timeout)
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
            autos = [a for vs in out.vehicles if (a := vs.at.get("auto_armed")) is not None]
            if len(autos) == len(out.vehicles):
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
