"""ArduPilot SITL vehicles for tests, `gcs demo --ardupilot` and `gcs bench link --ardupilot`.

SITL listens on TCP 5760 + 10·I on every interface, so it only ever runs inside a private network
namespace where loopback is all there is, with the GCS in the same namespace:

- `NetNamespace()` makes one (held by a sleeping `unshare -n` child); `with ns.entered():` moves the
  calling thread into it, and processes started from that thread are born in it;
- `reexec_in_private_netns(argv)` runs a whole command in a fresh one (the demo and the bench do);
- `SitlFleet` starts the binaries and refuses to start unless its thread is in such a namespace.

The binaries are found in `$ELAIA_ARDUPILOT_SITL` or `../shared/ardupilot-sitl` beside the checkout.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import socket
import subprocess
import tempfile
import threading
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from gcs.netns import (
    SitlError,
    _die_with_parent,
    only_loopback,
)
from missions.model import Mission
from vehicles.geo import to_latlon

BINARIES = {"copter": ("arducopter", "+", "copter.parm"), "rover": ("ardurover", "rover", "rover.parm")}
# parameters ArduPilot reads only at boot, that SITL ignores in a --defaults file: set, then a reboot
REBOOT_PARAMS = frozenset({"CAM1_TYPE"})
CAMERA_PARAMS = {"CAM1_TYPE": 1.0}  # a servo-triggered camera: DO_DIGICAM_CONTROL shoots, CAMERA_FEEDBACK says so
BASE_PORT = 5760
_ENV = "ELAIA_ARDUPILOT_SITL"


def find_sitl() -> Path | None:
    """The folder holding `arducopter` and `ardurover`, or None."""
    candidates = [os.environ.get(_ENV), Path(__file__).resolve().parents[1].parent / "shared" / "ardupilot-sitl"]
    for c in candidates:
        if c and all((Path(c) / b).is_file() and os.access(Path(c) / b, os.X_OK) for b, _, _ in BINARIES.values()):
            return Path(c)
    return None


def sitl_unavailable() -> str | None:
    """Why ArduPilot SITL cannot run here (no binaries, no private network namespace), or None."""
    if find_sitl() is None:
        return f"no ArduPilot SITL binaries (set ${_ENV} or put them in ../shared/ardupilot-sitl)"
    if shutil.which("unshare") is None:
        return "no `unshare` command to make a private network namespace"
    try:
        r = subprocess.run(["unshare", "-n", "true"], capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.TimeoutExpired) as e:
        return f"`unshare -n` failed: {e}"
    if r.returncode != 0:
        return f"`unshare -n` is not allowed here: {r.stderr.strip() or r.returncode}"
    return None


@dataclass(frozen=True, kw_only=True)
class SitlVehicle:
    """One SITL instance: TCP port 5760 + 10·instance, MAV_SYSID `sysid`, starting at `home`."""

    name: str
    kind: str  # copter | rover
    sysid: int
    instance: int
    lat: float
    lon: float
    alt: float = 0.0
    heading: float = 0.0
    params: Mapping[str, float] = field(default_factory=dict)

    @property
    def port(self) -> int:
        return BASE_PORT + 10 * self.instance

    @property
    def url(self) -> str:
        return f"tcp://127.0.0.1:{self.port}"


def vehicles_for(mission: Mission, params: Mapping[str, Mapping[str, float]] | None = None) -> list[SitlVehicle]:
    """A SITL instance per vehicle of the mission, at its start point, with its sysid (instances 0, 1, …)."""
    out = []
    for i, (name, v) in enumerate(mission.vehicles.items()):
        if v.kind not in BINARIES:
            raise SitlError(f"vehicle {name}: no ArduPilot SITL binary for kind {v.kind!r}")
        east, north = mission.map.points[v.start]
        lat, lon = to_latlon(mission.origin.lat, mission.origin.lon, east, north)
        out.append(
            SitlVehicle(
                name=name,
                kind=v.kind,
                sysid=v.sysid,
                instance=i,
                lat=lat,
                lon=lon,
                alt=mission.origin.alt,
                # a vehicle the mission gives a camera has one on SITL too (its photos are the evidence)
                params={
                    **(CAMERA_PARAMS if any(s.startswith("cam") for s in v.services) else {}),
                    **(params or {}).get(name, {}),
                },
            )
        )
    return out


def on_sitl(mission: Mission, vehicles: Sequence[SitlVehicle]) -> Mission:
    """The mission with each vehicle's link pointed at its SITL instance."""
    from dataclasses import replace

    urls = {v.name: v.url for v in vehicles}
    return replace(mission, vehicles={n: replace(v, link=urls.get(n, v.link)) for n, v in mission.vehicles.items()})


class SitlFleet:
    """SITL processes for `vehicles`, each in its own temporary folder (SITL writes eeprom.bin there).

    with ns.entered(), SitlFleet(vehicles, speedup=5) as fleet:
        ...  # connect to v.url for v in vehicles; fleet.kill("a") to lose one
    """

    def __init__(
        self, vehicles: Sequence[SitlVehicle], *, speedup: float = 5.0, binaries: Path | None = None, wipe: bool = True
    ) -> None:
        self.vehicles = {v.name: v for v in vehicles}
        self.speedup, self.wipe = speedup, wipe
        found = binaries or find_sitl()
        if found is None:
            raise SitlError(sitl_unavailable() or "no SITL binaries")
        self.binaries: Path = found
        self.procs: dict[str, subprocess.Popen] = {}
        self._dir = tempfile.TemporaryDirectory(prefix="elaia-sitl-")

    def start(self, timeout: float = 30.0) -> None:
        """Start every instance and wait until each accepts TCP connections."""
        if not only_loopback():
            raise SitlError(
                "refusing to start SITL outside a private network namespace (it listens on every "
                "interface): use NetNamespace or reexec_in_private_netns"
            )
        for v in self.vehicles.values():
            self._launch(v)
        deadline = time.monotonic() + timeout
        for v in self.vehicles.values():
            self._wait_port(v, deadline)
        for v in self.vehicles.values():
            boot = {k: val for k, val in v.params.items() if k in REBOOT_PARAMS}
            if boot:
                set_and_reboot(v, boot, timeout=timeout)
                self._wait_port(v, time.monotonic() + timeout)

    def _launch(self, v: SitlVehicle) -> None:
        binary, model, defaults = BINARIES[v.kind]
        cwd = Path(self._dir.name) / v.name
        cwd.mkdir(exist_ok=True)
        own = cwd / "elaia.parm"
        # not the boot-time ones: a value equal to the file's default is not saved, and lost at the reboot
        at_boot = {k: val for k, val in v.params.items() if k not in REBOOT_PARAMS}
        own.write_text("".join(f"{k} {val:g}\n" for k, val in {"MAV_SYSID": v.sysid, **at_boot}.items()))
        args = [
            str(self.binaries / binary),
            "--model",
            model,
            "--speedup",
            f"{self.speedup:g}",
            "-I",
            str(v.instance),
            "--home",
            f"{v.lat:.7f},{v.lon:.7f},{v.alt:g},{v.heading:g}",
            "--defaults",
            f"{self.binaries / defaults},{own}",
            "--sim-address=127.0.0.1",
        ]
        if self.wipe and not REBOOT_PARAMS & set(v.params):  # a reboot runs the same command: -w would wipe them
            args.insert(1, "-w")
        log = open(cwd / "sitl.log", "wb")  # noqa: SIM115 (the process owns it; closed in stop)
        self.procs[v.name] = subprocess.Popen(
            args, cwd=cwd, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, preexec_fn=_die_with_parent
        )
        log.close()

    def _wait_port(self, v: SitlVehicle, deadline: float) -> None:
        while True:
            proc = self.procs[v.name]
            if proc.poll() is not None:
                raise SitlError(
                    f"{v.name}: {BINARIES[v.kind][0]} exited with {proc.returncode}: {self.log_tail(v.name)}"
                )
            try:
                # a bare connect is enough: SITL takes the next client once this one goes
                with socket.create_connection(("127.0.0.1", v.port), timeout=0.5):
                    return
            except OSError:
                if time.monotonic() > deadline:
                    raise SitlError(f"{v.name}: SITL not listening on {v.port}: {self.log_tail(v.name)}") from None
                time.sleep(0.1)

    def log_tail(self, name: str, lines: int = 15) -> str:
        path = Path(self._dir.name) / name / "sitl.log"
        try:
            return "\n".join(path.read_text(errors="replace").splitlines()[-lines:])
        except OSError:
            return ""

    def kill(self, name: str) -> None:
        """Kill one instance at once (the vehicle and its link are gone)."""
        proc = self.procs.get(name)
        if proc is not None and proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)

    def stop(self) -> None:
        for proc in self.procs.values():
            if proc.poll() is None:
                proc.terminate()
        for proc in self.procs.values():
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=5)
        self._dir.cleanup()

    def __enter__(self) -> SitlFleet:
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop()


def set_and_reboot(v: SitlVehicle, params: Mapping[str, float], *, timeout: float = 30.0) -> None:
    """Set parameters ArduPilot reads only at boot (each echoed by PARAM_VALUE), then reboot the instance;
    returns once the instance has closed the connection to restart."""
    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    deadline = time.monotonic() + timeout
    with socket.create_connection(("127.0.0.1", v.port), timeout=1.0) as sock:
        sock.settimeout(0.2)

        class _Out:
            def write(self, b: bytes) -> None:
                sock.sendall(b)

        mav = mavlink.MAVLink(_Out(), srcSystem=255, srcComponent=mavlink.MAV_COMP_ID_MISSIONPLANNER)
        parser = mavlink.MAVLink(None)
        parser.robust_parsing = True

        def read(until: float, pred) -> bool:
            while time.monotonic() < until:
                try:
                    data = sock.recv(4096)
                except TimeoutError:
                    continue
                if any(pred(msg) for msg in parser.parse_buffer(data) or []):
                    return True
            return False

        # booted first (a parameter set while it boots was not kept over the reboot on 4.7 SITL)
        def booted(m) -> bool:
            # out of BOOT (STANDBY, or CRITICAL: a rover whose EKF has no GPS lock yet says so, disarmed)
            return (
                m.get_type() == "HEARTBEAT"
                and m.get_srcSystem() == v.sysid
                and m.system_status not in (mavlink.MAV_STATE_UNINIT, mavlink.MAV_STATE_BOOT)
            )

        if not read(deadline, booted):
            raise SitlError(f"{v.name}: not booted within {timeout:g} s")
        left = dict(params)
        while left:
            if time.monotonic() > deadline:
                raise SitlError(f"{v.name}: parameters {sorted(left)} not set within {timeout:g} s")
            for name, value in left.items():
                mav.param_set_send(v.sysid, 1, name.encode(), float(value), mavlink.MAV_PARAM_TYPE_REAL32)

            def echoed(msg) -> bool:
                if msg.get_type() == "PARAM_VALUE" and left.get(msg.param_id) == msg.param_value:
                    left.pop(msg.param_id)
                return not left

            read(time.monotonic() + 1.0, echoed)
        read(time.monotonic() + 1.0, lambda m: False)  # the parameter written to storage before the reboot
        mav.command_long_send(v.sysid, 1, mavlink.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 0, 1, 0, 0, 0, 0, 0, 0)
        while time.monotonic() < deadline:
            try:
                if not sock.recv(4096):
                    return  # closed: the instance restarts
            except TimeoutError:
                continue
            except OSError:
                return
    raise SitlError(f"{v.name}: no reboot within {timeout:g} s")


class Companion:
    """What stands beside a SITL vehicle on its second serial port (TCP 5762 + 10·I), which ArduPilot
    routes to the GCS: its payloads as MAVLink components (a camera on 100, …) with their own heartbeats,
    and, for demos and tests, the world acting on the vehicle (a parameter, an obstacle as a fence).

    It speaks MAVLink with pymavlink's codec on its own socket, in its own thread, independent of the GCS.
    """

    ENVIRONMENT = 245  # the sysid the world's own messages come from (not a vehicle, not the GCS)

    def __init__(self, vehicle: SitlVehicle, components: Mapping[int, int], *, speedup: float = 1.0) -> None:
        from pymavlink.dialects.v20 import ardupilotmega as mavlink

        self._m = mavlink
        self.vehicle, self.speedup = vehicle, speedup
        self.status = {c: mavlink.MAV_STATE_ACTIVE for c in components}
        self.types = dict(components)
        self.port = vehicle.port + 2
        self._sock: socket.socket | None = None
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._fence: list | None = None
        self._acked = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"companion-{vehicle.name}", daemon=True)

    def start(self, timeout: float = 20.0) -> Companion:
        deadline = time.monotonic() + timeout
        while True:
            try:
                self._sock = socket.create_connection(("127.0.0.1", self.port), timeout=1.0)
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise SitlError(f"{self.vehicle.name}: nothing on its second serial port {self.port}") from None
                time.sleep(0.2)
        self._sock.settimeout(0.1)
        self._thread.start()
        return self

    def _mav(self, sysid: int, compid: int):
        assert self._sock is not None, "start() connects before the thread runs"
        sock: socket.socket = self._sock

        class _Out:
            def write(self, b: bytes) -> None:
                with contextlib.suppress(OSError):
                    sock.sendall(b)

        return self._m.MAVLink(_Out(), srcSystem=sysid, srcComponent=compid)

    def _run(self) -> None:
        assert self._sock is not None, "start() connects before the thread runs"
        comps = {c: self._mav(self.vehicle.sysid, c) for c in self.types}
        world = self._mav(self.ENVIRONMENT, self._m.MAV_COMP_ID_MISSIONPLANNER)
        parser = self._m.MAVLink(None)
        parser.robust_parsing = True
        next_beat = 0.0
        while not self._stop.is_set():
            now = time.monotonic()
            if now >= next_beat:
                next_beat = now + 1.0 / self.speedup
                with self._lock:
                    for c, mav in comps.items():
                        mav.heartbeat_send(self.types[c], self._m.MAV_AUTOPILOT_INVALID, 0, 0, self.status[c])
            try:
                data = self._sock.recv(4096)
            except TimeoutError:
                continue
            except OSError:
                return
            if not data:
                return
            for msg in parser.parse_buffer(data) or []:
                self._on(msg, world)

    def _on(self, msg, world) -> None:
        """Serve the vehicle's requests for the fence being sent (the mission protocol, vehicle-driven)."""
        kind = msg.get_type()
        if getattr(msg, "target_system", None) != self.ENVIRONMENT or self._fence is None:
            return
        if kind in ("MISSION_REQUEST", "MISSION_REQUEST_INT") and msg.seq < len(self._fence):
            world.send(self._fence[msg.seq])
        elif kind == "MISSION_ACK":
            self._acked.set()

    def set_status(self, compid: int, status: int) -> None:
        """The component's heartbeat says `status` from now on (e.g. MAV_STATE_CRITICAL: it failed)."""
        with self._lock:
            self.status[compid] = status

    def set_param(self, name: str, value: float) -> None:
        mav = self._mav(self.ENVIRONMENT, self._m.MAV_COMP_ID_MISSIONPLANNER)
        mav.param_set_send(self.vehicle.sysid, 1, name.encode(), float(value), self._m.MAV_PARAM_TYPE_REAL32)

    def change_speed(self, speed: float) -> None:
        """MAV_CMD_DO_CHANGE_SPEED (ground speed): it holds until the vehicle next enters AUTO; a WP_SPEED
        change would not, as ArduPilot reads it only then."""
        mav = self._mav(self.ENVIRONMENT, self._m.MAV_COMP_ID_MISSIONPLANNER)
        mav.command_long_send(
            self.vehicle.sysid, 1, self._m.MAV_CMD_DO_CHANGE_SPEED, 0, 1, float(speed), -1, 0, 0, 0, 0
        )

    def exclusion_circle(self, lat: float, lon: float, radius: float, timeout: float = 10.0) -> bool:
        """Put an obstacle on the ground: a circular exclusion fence, enabled, that stops the vehicle in
        HOLD (FENCE_ACTION 2) where it would enter it. True once the vehicle took the fence."""
        m = self._m
        item = m.MAVLink_mission_item_int_message(
            self.vehicle.sysid,
            1,
            0,
            m.MAV_FRAME_GLOBAL,
            m.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
            0,
            1,
            radius,
            0,
            0,
            0,
            round(lat * 1e7),
            round(lon * 1e7),
            0,
            m.MAV_MISSION_TYPE_FENCE,
        )
        self._fence, self._acked = [item], threading.Event()
        world = self._mav(self.ENVIRONMENT, m.MAV_COMP_ID_MISSIONPLANNER)
        for name, value in (("FENCE_TYPE", 4), ("FENCE_ACTION", 2), ("FENCE_ENABLE", 1)):
            self.set_param(name, value)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            world.mission_count_send(self.vehicle.sysid, 1, 1, m.MAV_MISSION_TYPE_FENCE)
            if self._acked.wait(1.0):
                return True
        return False

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2)
        if self._sock is not None:
            self._sock.close()
