"""A fleet of stub vehicles on their links, on one asyncio loop (or in a background thread).

fleet = StubFleet.from_mission_file("missions/examples/paper.yaml", speedup=20)
async with fleet:
    ...  # a GCS talks to the vehicles
    fleet.state(1).mode_name

fleet = StubFleet([VehicleSpec(kind="copter", sysid=1, lat=43.565, lon=1.474)],
                  link="udpout://127.0.0.1:0").run_in_thread()
host, port = fleet.address()   # where the stub listens
fleet.close()

A little over 400 lines: the fleet's clock, its routing by sysid and its faults on the wire are one loop.
"""

from __future__ import annotations

import asyncio
import contextlib
import hashlib
import logging
import os
import random
import struct
import threading
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import replace
from pathlib import Path

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_stub import faults as F
from sitl_stub.gcs_filter import GCS_SYSID
from sitl_stub.gcs_filter import gcs_sysids as gcs_sysids_of
from sitl_stub.missionfile import load_vehicles
from sitl_stub.transport import Encoder, Endpoint, LinkUrl, Signing, make_endpoint, parse_link
from sitl_stub.vehicle import BOOT_TIME_S, Out, SimVehicle, VehicleSpec, VehicleState

log = logging.getLogger("sitl_stub")

TICK_S = 0.02  # wall-clock period of the simulation loop
KEY_ENV = "ELAIA_SIGNING_KEY"  # the GCS reads the same variable: one key for both sides of a test bench


def _key_from_text(text: str) -> bytes:
    """64 hex digits are the key; any other text is a passphrase hashed with SHA-256 (MAVProxy's and the
    GCS's rule, so that one passphrase gives both sides the same key)."""
    text = text.strip()
    if not text:
        raise F.StubConfigError("the signing key is empty")
    try:
        key = bytes.fromhex(text) if len(text) == 64 else b""
    except ValueError:
        key = b""
    return key or hashlib.sha256(text.encode("utf-8")).digest()


def _key_from_file(path: Path) -> bytes:
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise F.StubConfigError(f"cannot read signing key file {path}: {exc.strerror}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        text = None
    if len(raw) == 32 and (text is None or not text.strip().isprintable()):
        return raw  # the key's 32 bytes themselves
    if text is None:
        raise F.StubConfigError(f"signing key file {path}: expected 64 hex digits, a passphrase or 32 bytes")
    return _key_from_text(text)


def load_signing_key(path: str | Path | None = None, environ: Mapping[str, str] | None = None) -> bytes | None:
    """The key from the file `path` if given, else from $ELAIA_SIGNING_KEY, else None (no signing).

    Never from the command line itself: a key there is visible to every user in `ps`.
    """
    if path is not None:
        p = Path(path)
        if not p.is_file():
            # Never echo the value: it may be the key itself, typed where a file name belongs.
            raise F.StubConfigError(
                "--signing-key takes a file holding the key (64 hex digits, a passphrase or "
                f"32 bytes), or set ${KEY_ENV}: a key on the command line shows in ps"
            )
        return _key_from_file(p)
    value = (os.environ if environ is None else environ).get(KEY_ENV)
    return _key_from_text(value) if value is not None else None


def parse_signing_key(value: bytes | str | Path | None) -> bytes | None:
    """A 32-byte key from bytes, 64 hex digits, or a file (64 hex digits, a passphrase or 32 bytes)."""
    if value is None:
        return None
    if isinstance(value, bytes):
        if len(value) != 32:
            raise F.StubConfigError("signing key must be 32 bytes")
        return value
    text = str(value).strip()
    if len(text) != 64 and Path(text).is_file():
        return _key_from_file(Path(text))
    try:
        key = bytes.fromhex(text)
    except ValueError:
        key = b""
    if len(key) != 32:
        # Never echo the value: it may be (most of) a secret.
        raise F.StubConfigError(
            "signing key must be 64 hex digits, or a file holding 64 hex digits, a passphrase or 32 bytes"
        )
    return key


class StubFleet:
    """Stub vehicles, their endpoints, the simulation loop and fault injection."""

    def __init__(
        self,
        vehicles: Iterable[VehicleSpec],
        *,
        link: str | None = None,
        speedup: float = 1.0,
        faults: Iterable[F.ScheduledFault] = (),
        signing_key: bytes | str | Path | None = None,
        ardupilot_legacy: bool = False,
        ready_after: float = 3.0,
        boot_time: float = BOOT_TIME_S,
        seed: int = 0,
        wall_clock: Callable[[], float] = time.time,
        gcs_sysids: Iterable[int] | None = (GCS_SYSID,),
    ) -> None:
        """`wall_clock`: wall seconds for the signing timestamps (tests move it to age the fleet);
        `gcs_sysids`: the ground stations every vehicle obeys (None: any, ArduPilot's default)."""
        specs = list(vehicles)
        if not specs:
            raise F.StubConfigError("a fleet needs at least one vehicle")
        if not speedup > 0:
            raise F.StubConfigError(f"speedup must be > 0, got {speedup!r}")
        if not boot_time >= 0:
            raise F.StubConfigError(f"boot_time must be >= 0, got {boot_time!r}")
        self.speedup = float(speedup)
        gcs = gcs_sysids_of(gcs_sysids)
        self._key = parse_signing_key(signing_key)
        # one signing state for every link and component: a frame replayed onto any of them is refused
        self._signing = Signing(self._key, clock=wall_clock) if self._key is not None else None
        self._links: dict[str, LinkUrl] = {}
        self._members: dict[str, list[SimVehicle]] = {}
        self.vehicles: dict[int, SimVehicle] = {}
        self._names: dict[str, int] = {}
        for spec in specs:
            url = spec.link or link
            if url is None:
                raise F.StubConfigError(f"vehicle sysid {spec.sysid}: no link (give link= or spec.link)")
            parsed = parse_link(url)
            if spec.sysid in self.vehicles:
                raise F.StubConfigError(f"two vehicles with sysid {spec.sysid}")
            v = SimVehicle(
                spec,
                speedup=self.speedup,
                ready_after=ready_after,
                legacy_requests=ardupilot_legacy,
                boot_time=boot_time,
                gcs=gcs,
            )
            self.vehicles[spec.sysid] = v
            if spec.name:
                self._names[spec.name] = spec.sysid
            self._links.setdefault(url, parsed)
            self._members.setdefault(url, []).append(v)
        self._schedule = sorted(faults, key=lambda s: s.at)
        for s in self._schedule:
            self._targets(s.vehicle, s.fault)  # bad names and payloads fail here, not mid-run
        self._rng = random.Random(seed)
        self._encoders: dict[tuple[int, int, int], Encoder] = {}
        self._endpoints: dict[str, Endpoint] = {}
        self._vehicle_url = {v.sysid: url for url, vs in self._members.items() for v in vs}
        self._task: asyncio.Task | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self.sim_time = 0.0
        self.stats = {"sent": 0, "received": 0, "dropped_out": 0, "dropped_in": 0, "duplicated": 0, "malformed": 0}

    @classmethod
    def from_mission_file(cls, path: str | Path, *, link: str | None = None, **kwargs) -> StubFleet:
        """Vehicles of a mission file on their links; `link` overrides every vehicle's link."""
        specs = load_vehicles(path)
        if link is not None:
            specs = tuple(replace(s, link=None) for s in specs)
        return cls(specs, link=link, **kwargs)

    # -- lifecycle ---------------------------------------------------------------------

    async def start(self) -> None:
        """Open every link and start simulating."""
        if self._task is not None:
            return
        self._loop = asyncio.get_running_loop()
        try:
            for url, parsed in self._links.items():
                ep = make_endpoint(parsed, self._on_message, self._signing)
                await ep.open()
                self._endpoints[url] = ep
        except OSError as exc:
            self._close_endpoints()
            raise F.StubConfigError(f"cannot open link {parsed.url}: {exc.strerror or exc}") from None
        self._task = asyncio.create_task(self._run(), name="sitl-stub")
        self._task.add_done_callback(_report_crash)

    async def stop(self) -> None:
        """Stop simulating and close every link."""
        task, self._task = self._task, None
        if task is not None:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task
        endpoints = list(self._endpoints.values())
        self._close_endpoints()
        for ep in endpoints:
            await ep.wait_closed()

    def _close_endpoints(self) -> None:
        for ep in self._endpoints.values():
            ep.close()
        self._endpoints.clear()

    async def __aenter__(self) -> StubFleet:
        await self.start()
        return self

    async def __aexit__(self, *exc) -> None:
        await self.stop()

    def run_in_thread(self, timeout: float = 10.0) -> StubFleet:
        """Run the fleet on its own event loop in a daemon thread; `close()` ends it.

        Idempotent, so `with StubFleet(...).run_in_thread() as fleet:` works too.
        """
        if self._thread is not None:
            return self
        started = threading.Event()
        error: list[BaseException] = []

        def main() -> None:
            loop = asyncio.new_event_loop()
            self._loop = loop
            try:
                loop.run_until_complete(self.start())
            except BaseException as exc:  # handed to the caller's thread below
                error.append(exc)
                started.set()
                loop.close()
                return
            started.set()
            try:
                loop.run_forever()
            finally:
                loop.run_until_complete(self.stop())
                loop.close()

        self._thread = threading.Thread(target=main, name="sitl-stub", daemon=True)
        self._thread.start()
        if not started.wait(timeout):
            raise TimeoutError("stub fleet did not start")
        if error:
            self._thread.join()
            self._thread = None
            raise error[0]
        return self

    def close(self) -> None:
        """Stop a fleet started with `run_in_thread()`."""
        if self._thread is None or self._loop is None:
            return
        self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join(10.0)
        self._thread = None

    def __enter__(self) -> StubFleet:
        return self.run_in_thread()

    def __exit__(self, *exc) -> None:
        self.close()

    # -- access --------------------------------------------------------------------------

    def address(self, url: str | None = None) -> tuple[str, int]:
        """Local (host, port) of the stub's socket for `url` (the only link if omitted)."""
        if url is None:
            if len(self._endpoints) != 1:
                raise ValueError(f"fleet has {len(self._endpoints)} links; name one of {list(self._endpoints)}")
            url = next(iter(self._endpoints))
        return self._endpoints[url].local_address

    def link_of(self, sysid: int) -> str:
        """The link URL a vehicle is on."""
        return self._vehicle_url[sysid]

    def state(self, sysid: int) -> VehicleState:
        """A snapshot of one vehicle (safe from another thread)."""
        return self._in_loop(lambda: self.vehicles[sysid].snapshot())

    def states(self) -> dict[int, VehicleState]:
        """Snapshots of every vehicle by sysid."""
        return self._in_loop(lambda: {s: v.snapshot() for s, v in self.vehicles.items()})

    def inject(self, sysid: int | str | None, fault: F.Fault) -> None:
        """Apply `fault` now to one vehicle (sysid or name) or to all (None)."""
        targets = self._targets(sysid, fault)

        def apply() -> None:
            for s in targets:
                self._emit(self.vehicles[s], self.vehicles[s].apply(fault))

        self._in_loop(apply)

    async def wait_until(
        self, predicate: Callable[[StubFleet], bool], timeout: float = 20.0, interval: float = 0.05
    ) -> None:
        """Poll `predicate(self)` until true; TimeoutError after `timeout` wall seconds."""
        deadline = time.monotonic() + timeout
        while not predicate(self):
            if time.monotonic() > deadline:
                raise TimeoutError("condition not met in time")
            await asyncio.sleep(interval)

    def _in_loop(self, fn):
        loop = self._loop
        if self._thread is None or loop is None or threading.current_thread() is self._thread:
            return fn()

        async def call():
            return fn()

        return asyncio.run_coroutine_threadsafe(call(), loop).result(10.0)

    def _targets(self, who: int | str | None, fault: F.Fault) -> list[int]:
        """Vehicles a fault applies to; a payload failure for 'all' hits those that have it."""
        sysids = self._resolve(who)
        if isinstance(fault, F.PayloadFailure) and fault.service is not None:
            having = [s for s in sysids if any(p.service == fault.service for p in self.vehicles[s].payloads)]
            if not having or (who is not None and len(having) != len(sysids)):
                raise F.StubConfigError(f"no payload {fault.service!r} on vehicle(s) {', '.join(map(str, sysids))}")
            return having
        return sysids

    def _resolve(self, who: int | str | None) -> list[int]:
        if who is None:
            return list(self.vehicles)
        if isinstance(who, str):
            if who not in self._names:
                raise F.StubConfigError(f"no vehicle named {who!r} (have {', '.join(self._names) or 'none'})")
            return [self._names[who]]
        if who not in self.vehicles:
            raise F.StubConfigError(f"no vehicle with sysid {who!r}")
        return [who]

    # -- the loop -----------------------------------------------------------------------

    async def _run(self) -> None:
        loop = asyncio.get_running_loop()
        last = loop.time()
        pending = list(self._schedule)
        while True:
            await asyncio.sleep(TICK_S)
            now = loop.time()
            dt = (now - last) * self.speedup
            last = now
            self.sim_time += dt
            while pending and pending[0].at <= self.sim_time:
                s = pending.pop(0)
                log.info("fault at %.1fs: %s on %s", s.at, s.fault, s.vehicle or "all")
                for sysid in self._targets(s.vehicle, s.fault):
                    self._emit(self.vehicles[sysid], self.vehicles[sysid].apply(s.fault))
            for v in self.vehicles.values():
                self._emit(v, v.advance(dt, now))

    def _on_message(self, ep: Endpoint, msg: mavlink.MAVLink_message) -> None:
        loop_now = asyncio.get_running_loop().time()
        members = self._members[ep.link.url]
        src = msg.get_srcSystem()
        if any(v.sysid == src for v in members):
            return  # our own traffic echoed back by a router
        target = getattr(msg, "target_system", 0)
        self.stats["received"] += 1
        for v in members:
            if target not in (0, v.sysid) or not v.link_up():
                continue
            if self._rng.random() < v.faults.loss:
                self.stats["dropped_in"] += 1
                continue
            copies = 2 if self._rng.random() < v.faults.duplication else 1
            for _ in range(copies):
                try:
                    outs = v.handle(msg, loop_now)
                except (ValueError, TypeError, OverflowError, AttributeError) as exc:
                    # A well-formed packet with values the simulator cannot use: diagnose, go on.
                    self.stats["malformed"] += 1
                    log.warning("vehicle %d ignored %s from %d: %s", v.sysid, msg.get_type(), src, exc)
                    continue
                self._emit(v, outs)

    def _emit(self, v: SimVehicle, outs: list[Out]) -> None:
        if not outs:
            return
        ep = self._endpoints.get(self._vehicle_url[v.sysid])
        if ep is None:
            return
        for compid, msg in outs:
            if not v.link_up():
                self.stats["dropped_out"] += 1
                continue
            if self._rng.random() < v.faults.loss:
                self.stats["dropped_out"] += 1
                continue
            key = (v.sysid, compid, v.parts.clock.boot_count)  # a reboot starts sequence numbers afresh
            enc = self._encoders.get(key)
            if enc is None:
                enc = self._encoders[key] = Encoder(v.sysid, compid, signing=self._signing)
            try:
                data = enc.encode(msg)
            except struct.error as exc:  # a field out of range: a simulator bug, never fatal
                log.error("vehicle %d could not pack %s: %s", v.sysid, msg.get_type(), exc)
                continue
            ep.send(data)
            self.stats["sent"] += 1
            if self._rng.random() < v.faults.duplication:
                ep.send(data)
                self.stats["duplicated"] += 1


def _report_crash(task: asyncio.Task) -> None:
    # A simulation bug must not die silently inside a background task.
    if not task.cancelled() and task.exception() is not None:
        log.error("stub simulation stopped", exc_info=task.exception())
