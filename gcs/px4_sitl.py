"""PX4 SITL vehicles in SIH mode (`../shared/px4-sitl`) for tests, `gcs demo --px4` and `gcs bench link --px4`.

Instance N is MAVLink system N + 1 and sends from UDP 18570 + N to 127.0.0.1:14550, so one GCS link
`udpin://127.0.0.1:14550` sees every instance. Like ArduPilot SITL it opens ports on every interface: it
only ever runs inside a private network namespace (`gcs.netns.NetNamespace`, `reexec_in_private_netns`).
PX4 also takes a host-wide lock, `/tmp/px4_lock-N`, and refuses a second instance N anywhere on the machine
("PX4 server already running"), so each process gets a private `/tmp` in a mount namespace of its own:
two test workers can then both fly instance 0, each in its network namespace.
The binary is found in `$ELAIA_PX4_SITL` or `../shared/px4-sitl` beside the checkout.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import signal
import subprocess
import tempfile
import threading
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from gcs.netns import SitlError, _die_with_parent, only_loopback
from gcs.sitl import sitl_unavailable

AIRFRAMES = {"copter": 10040, "rover": 10045}  # SIH quadrotor, SIH Ackermann rover
GCS_URL = "udpin://127.0.0.1:14550"
# PX4's camera trigger (time based on command, MAVLink interface): a DO_DIGICAM_CONTROL shoots, CAMERA_TRIGGER says so
CAMERA_PARAMS = {"TRIG_MODE": 1.0, "TRIG_INTERFACE": 3.0}
_ENV = "ELAIA_PX4_SITL"
_CLONE_NEWNS = 0x00020000
_MS_BIND, _MS_REC, _MS_PRIVATE = 0x1000, 0x4000, 0x40000
_TMP = Path("/tmp")


def find_px4() -> Path | None:
    """The folder holding PX4's `px4`, `etc/`, `modules.txt` (and `run.sh`, which we follow), or None."""
    candidates = [
        os.environ.get(_ENV),
        Path(__file__).resolve().parents[1].parent / "shared" / "px4-sitl",
    ]
    for c in candidates:
        if c and (Path(c) / "run.sh").is_file() and os.access(Path(c) / "px4", os.X_OK):
            return Path(c)
    return None


def px4_unavailable() -> str | None:
    """Why PX4 SITL cannot run here (no binary, no private network namespace), or None."""
    if find_px4() is None:
        return f"no PX4 SITL (set ${_ENV} or put it in ../shared/px4-sitl)"
    why = sitl_unavailable()
    return why if why and "unshare" in why else None


@dataclass(frozen=True, kw_only=True)
class Px4Vehicle:
    """One PX4 SITL instance: MAV_SYS_ID = instance + 1, its home where SIH puts it."""

    name: str
    kind: str  # copter | rover
    instance: int
    # set at boot (rcS reads PX4_PARAM_*): a camera triggered over MAVLink, so a photo item gives CAMERA_TRIGGER
    params: Mapping[str, float] = field(default_factory=lambda: dict(CAMERA_PARAMS))

    @property
    def sysid(self) -> int:
        return self.instance + 1

    @property
    def airframe(self) -> int:
        return AIRFRAMES[self.kind]


class Px4Fleet:
    """PX4 processes for `vehicles`, each in its own temporary working folder, for at most `seconds`.

    with ns.entered(), Px4Fleet([Px4Vehicle(name="q", kind="copter", instance=0)]) as fleet:
        ...  # open_link(GCS_URL); fleet.kill("q") to lose one
    """

    def __init__(self, vehicles: Sequence[Px4Vehicle], *, seconds: float = 600.0, home: Path | None = None) -> None:
        self.vehicles = {v.name: v for v in vehicles}
        self.seconds = seconds
        found = home or find_px4()
        if found is None:
            raise SitlError(px4_unavailable() or "no PX4 SITL")
        self.home: Path = found
        self.procs: dict[str, subprocess.Popen] = {}
        self._timer: threading.Timer | None = None
        self._dir = tempfile.TemporaryDirectory(prefix="elaia-px4-")

    def start(self) -> None:
        if not only_loopback():
            raise SitlError(
                "refusing to start PX4 SITL outside a private network namespace (it opens UDP ports "
                "on every interface): use NetNamespace or reexec_in_private_netns"
            )
        for v in self.vehicles.values():
            self.procs[v.name] = self._launch(v)
        # the bound on their life: killed after `seconds` whatever happens to the caller
        self._timer = threading.Timer(self.seconds, self._expire)
        self._timer.daemon = True
        self._timer.start()

    def _launch(self, v: Px4Vehicle) -> subprocess.Popen:
        """What `run.sh` does (module links in a fresh working folder), but px4 itself is our child: it dies
        with the thread that started it (PR_SET_PDEATHSIG), where run.sh's `timeout` would leave it running."""
        work = Path(self._dir.name) / v.name
        (work / "bin").mkdir(parents=True)
        (work / "rootfs").mkdir()
        px4 = work / "bin" / "px4"
        px4.symlink_to(self.home / "px4")
        for module in (self.home / "modules.txt").read_text().split():
            (work / "bin" / f"px4-{module}").symlink_to("px4")
        shutil.copy(self.home / "px4-alias.sh", work / "bin")
        env = {
            **os.environ,
            "PX4_SYS_AUTOSTART": str(v.airframe),
            "PX4_SIMULATOR": "sihsim",
            **{f"PX4_PARAM_{k}": f"{val:g}" for k, val in v.params.items()},
            "PATH": f"{work / 'bin'}:{os.environ.get('PATH', '')}",
        }
        log = open(Path(self._dir.name) / f"{v.name}.log", "wb")  # noqa: SIM115 (the process owns it)
        try:
            return subprocess.Popen(
                [
                    str(px4),
                    "-d",
                    str(self.home / "etc"),
                    "-s",
                    "etc/init.d-posix/rcS",
                    "-i",
                    str(v.instance),
                ],
                cwd=work / "rootfs",
                env=env,
                stdout=log,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL,
                # the fleet's folder and PX4's own (either may be under /tmp, as a checkout may be)
                preexec_fn=_PrivateTmp(work / "tmp", keep=(Path(self._dir.name), self.home)),
                start_new_session=True,
            )
        finally:
            log.close()

    def _expire(self) -> None:
        for name in list(self.procs):
            self.kill(name)

    def log_tail(self, name: str, lines: int = 15) -> str:
        try:
            text = (Path(self._dir.name) / f"{name}.log").read_text(errors="replace")
        except OSError:
            return ""
        return "\n".join(text.splitlines()[-lines:])

    def kill(self, name: str) -> None:
        """Kill one instance at once (its process group: px4 and the threads it forks)."""
        proc = self.procs.get(name)
        if proc is not None and proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)

    def stop(self) -> None:
        if self._timer is not None:
            self._timer.cancel()
        for proc in self.procs.values():
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGTERM)
        for name, proc in self.procs.items():
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.kill(name)
        self._dir.cleanup()

    def __enter__(self) -> Px4Fleet:
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop()


class _PrivateTmp:
    """Run in the child between fork and exec: die with the parent, and see `tmp` as `/tmp`.

    Every folder in `keep` (the fleet's folder with px4's working folder and links, PX4's own folder) stays at
    its own path: those under `/tmp` are bound inside `tmp` before `tmp` covers `/tmp`. Where mounts are not
    allowed the child keeps the host's `/tmp`, and a second instance N says so in its log ("PX4 server
    already running").
    """

    def __init__(self, tmp: Path, *, keep: Sequence[Path]) -> None:
        tmp.mkdir(parents=True, exist_ok=True)
        self.tmp = tmp
        under_tmp = sorted({k.resolve() for k in keep if k.resolve().is_relative_to(_TMP)})
        # a folder inside another kept one comes along with it
        outer = [k for k in under_tmp if not any(k != o and k.is_relative_to(o) for o in under_tmp)]
        self.binds: list[tuple[Path, Path]] = []
        for k in outer:
            at = tmp / k.relative_to(_TMP)
            at.mkdir(parents=True, exist_ok=True)
            self.binds.append((k, at))

    def __call__(self) -> None:
        _die_with_parent()
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.unshare(_CLONE_NEWNS) != 0:
            return
        # private first, or our binds would propagate back into the host's mount table
        if libc.mount(b"none", b"/", None, _MS_REC | _MS_PRIVATE, None) != 0:
            return
        for source, at in self.binds:
            libc.mount(os.fsencode(source), os.fsencode(at), None, _MS_BIND | _MS_REC, None)
        libc.mount(os.fsencode(self.tmp), os.fsencode(_TMP), None, _MS_BIND | _MS_REC, None)
