"""The `Link` facade: one transport, the GCS identity, the vehicle registry and protocol operations.

async with open_link("udpin://127.0.0.1:14550") as link:
    await link.wait_vehicle(1, timeout=10)
    await link.upload(1, items, progress=print)
    await link.verify(1, items)
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import re
import time
from collections.abc import AsyncIterator, Callable, Hashable, Sequence
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from vehicles.firmware import GENERIC, Firmware, differences
from vehicles.items import MissionItem
from vehicles.link import commands as cmd
from vehicles.link import mission as proto
from vehicles.link.codec import GCS_COMPID, GCS_SYSID, Decoder, Encoder
from vehicles.link.errors import (
    CommandRejected,
    LinkClosed,
    LinkError,
    MissionRejected,
    SignatureRejected,
    SigningRefused,
    TransferTimeout,
    UnsignedFrames,
    VehicleNotFound,
    VerifyFailed,
)
from vehicles.link.protocol import Done, Failed, Operation, Progress, ProtocolTimeouts, Step, Target
from vehicles.link.registry import Registry, VehicleAppeared, VehicleState
from vehicles.link.signing import Rejection, SigningKey, SigningState
from vehicles.link.tlog import TlogWriter
from vehicles.link.transport import Transport, open_transport

ProgressCallback = Callable[[Progress], None]
_TICK = 0.02  # seconds between timeout checks: well under the 250 ms item timeout
STREAMS_STALE = 3.0  # seconds without a position before the telemetry streams are asked for again
BOOT_WAIT = 30.0  # seconds a booting vehicle's mission store is waited for
_BOOT_RETRY = 0.5
_NO_ITEM = 65535  # MISSION_CURRENT's seq/total for "no mission" (uint16 -1)
REBIND_QUIET = 3.0  # seconds a vehicle's bound address must be silent before a signed heartbeat moves it
CONFLICT_REPORT_EVERY = 10.0  # seconds between two reports of new addresses claiming one vehicle (a flood of
# new source ports must not become a flood of warnings)
log = logging.getLogger("vehicles.link")


def _store_not_up(result: str | None, said: str | None) -> bool:
    """ArduPilot's NO_SPACE while booting says "Only 0 items are supported"; a full store names its size.

    Nothing else is retried: a NO_SPACE without those words, or a DENIED, is the vehicle's answer.
    """
    m = re.search(r"only (\d+) items", said or "", re.IGNORECASE)
    return result == "MAV_MISSION_NO_SPACE" and m is not None and m.group(1) == "0"


@dataclass(frozen=True, kw_only=True)
class Received:
    """A message from a vehicle, as the link's subscribers see it."""

    sysid: int
    compid: int
    msg: Any
    time: float


@dataclass(frozen=True, kw_only=True)
class OperationEvent:
    """Progress or the outcome of an operation on one vehicle."""

    sysid: int
    event: Progress | Done | Failed


@dataclass(frozen=True, kw_only=True)
class PeerConflict:
    """Another address claims a vehicle's sysid: its frames are ignored (the vehicle keeps `bound`)
    until the operator accepts it (`Link.accept_peer`), or, on a signed link, until a signed heartbeat
    comes from it after `bound` has been silent for REBIND_QUIET seconds."""

    sysid: int
    bound: Hashable
    claimant: Hashable  # the last address heard claiming it
    time: float  # when an address other than `bound` was first heard claiming it
    frames: int  # frames ignored so far, from every such address
    addresses: int = 1  # how many such addresses were heard (in a row of changes: at most this many)

    def describe(self) -> str:
        others = f" (and {self.addresses - 1} other address(es) before it)" if self.addresses > 1 else ""
        return (
            f"vehicle {self.sysid}: {_addr(self.claimant)}{others} claims its sysid; the vehicle is bound "
            f"to {_addr(self.bound)}: {self.frames} frame(s) ignored, no reply goes there"
        )


@dataclass(frozen=True, kw_only=True)
class PeerMoved:
    """A vehicle's bound address changed (the operator accepted it, or a signed heartbeat moved it)."""

    sysid: int
    old: Hashable
    new: Hashable
    time: float
    why: str


def _addr(peer: Hashable) -> str:
    return f"{peer[0]}:{peer[1]}" if isinstance(peer, tuple) and len(peer) == 2 else str(peer)


@dataclass(kw_only=True)
class _Claim:
    claimant: Hashable
    first: float
    frames: int = 0
    addresses: int = 1
    reported: float = float("-inf")


def _raise_for(failure: Failed, sysid: int) -> None:
    kw = {"origin": failure.op, "sysid": sysid, "result": failure.result}
    if failure.kind == "timeout":
        raise TransferTimeout(failure.message, **kw)
    if failure.op in ("upload", "download", "clear"):
        raise MissionRejected(failure.message, **kw)
    raise CommandRejected(failure.message, reason=failure.reason, **kw)


class _Running:
    def __init__(self, sysid: int, op: Operation, future: asyncio.Future, progress: ProgressCallback | None):
        self.sysid, self.op, self.future, self.progress = sysid, op, future, progress


class Link:
    """A MAVLink link to any number of vehicles, routed by sysid; see `open_link`."""

    def __init__(
        self,
        transport_factory: Callable[..., Any],
        *,
        timeouts: ProtocolTimeouts | None = None,
        signing_key: SigningKey | None = None,
        allow_unsigned: bool = False,
        signing: SigningState | None = None,
        tlog: str | None = None,
        sysid: int = GCS_SYSID,
        compid: int = GCS_COMPID,
        heartbeat_interval: float | None = 1.0,
        wall_clock: Callable[[], float] = time.time,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        """`signing`: a signing state shared with other links (one stream table for all: a frame replayed
        onto another link is refused too); else one is made for `signing_key` (None: no signing)."""
        self._transport_factory = transport_factory
        self.timeouts = timeouts or ProtocolTimeouts()
        self.sysid, self.compid = sysid, compid
        self._wall, self._clock = wall_clock, clock  # wall time for tlog/signing stamps, monotonic for timeouts
        self.signing = (
            signing
            if signing is not None
            else SigningState(signing_key, allow_unsigned=allow_unsigned, wall_clock=wall_clock)
        )
        self._key = self.signing.key
        self._encoder = Encoder(sysid=sysid, compid=compid, signing=self.signing)
        # One decoder for every peer: a datagram holds whole frames and the signing streams live in the
        # shared state, so nothing is kept per address (the stream transports have one peer anyway).
        self._decoder = Decoder(signing=self.signing, allow_unsigned=allow_unsigned)
        self._datagram = False
        # Peer binding: each vehicle's address, learnt from its first heartbeat (or the one peer of
        # udpout/tcp/serial); frames claiming its sysid from elsewhere are ignored and reported.
        self._peer_of: dict[int, Hashable] = {}
        self._addresses: tuple[Hashable, ...] = ()  # the bound addresses, each once: where broadcasts go
        self._heard_at: dict[int, float] = {}  # sysid -> when its bound address last sent a valid frame
        self._claims: dict[int, _Claim] = {}  # sysid -> the last other address claiming it (at most 256)
        self.frames_sent = 0  # datagrams/writes handed to the transport (the heartbeat-rate measurement)
        self.registry = Registry(own_sysid=sysid)
        self._tlog_path = tlog
        self._tlog: TlogWriter | None = None
        self._heartbeat_interval = heartbeat_interval
        self._running: list[_Running] = []
        self._locks: dict[tuple[int, str], asyncio.Lock] = {}
        self._subscribers: set[asyncio.Queue] = set()
        self.events_dropped = 0
        self._tasks: list[asyncio.Task] = []
        self._changed = asyncio.Event()
        self._streams_asked: dict[int, float] = {}
        self.transport: Transport | None = None

    @property
    def url(self) -> str:
        return str(self.transport.url) if self.transport is not None else "(not open)"

    def __repr__(self) -> str:
        return f"Link({self.url}, signing={'on' if self._key else 'off'}, vehicles={len(self.registry.vehicles())})"

    @property
    def signed(self) -> bool:
        """True when this link signs its frames and checks the vehicles'."""
        return self._key is not None

    # -- life cycle -------------------------------------------------------------------------

    async def open(self) -> Link:
        self._loop = asyncio.get_running_loop()
        if self._tlog_path:
            self._tlog = TlogWriter(self._tlog_path)  # first: a bad tlog path must not leak a socket
        try:
            self.transport = await self._transport_factory(self._on_bytes)
        except BaseException:
            if self._tlog is not None:
                self._tlog.close()
            raise
        self._datagram = self.transport.datagram
        self._tasks.append(self._loop.create_task(self._ticker()))
        if self._heartbeat_interval:
            self._tasks.append(self._loop.create_task(self._heartbeats()))
        return self

    async def close(self) -> None:
        for task in self._tasks:
            task.cancel()
        for task in self._tasks:
            with contextlib.suppress(asyncio.CancelledError):
                await task
        self._tasks.clear()
        for run in list(self._running):
            if not run.future.done():
                run.future.set_exception(LinkClosed("the link was closed", origin=run.op.name, sysid=run.sysid))
        if self.transport is not None:
            self.transport.close()
        if self._tlog is not None:
            self._tlog.close()

    async def __aenter__(self) -> Link:
        return await self.open()

    async def __aexit__(self, *exc) -> None:
        await self.close()

    def now(self) -> float:
        return self._clock()

    # -- bytes in and out -------------------------------------------------------------------

    def send(self, msg, sysid: int | None = None) -> None:
        """Send one message to a vehicle's bound address (to every bound address when sysid is None or not
        bound); a single-peer transport sends to its peer. An address no vehicle is bound to gets nothing."""
        frame = self._encoder.encode(msg)
        if self._tlog is not None:
            self._tlog.write(frame, self._wall())
        transport = self.transport
        if transport is None:
            return
        if transport.single_peer:
            transport.send(frame)
            self.frames_sent += 1
            return
        peer = self._peer_of.get(sysid) if sysid is not None else None
        for p in (peer,) if peer is not None else self._addresses:
            transport.send(frame, p)
            self.frames_sent += 1

    def _on_bytes(self, data: bytes, peer: Hashable) -> None:
        now = self._clock()
        for msg in self._decoder.feed(data, datagram=self._datagram, peer=peer):
            self._receive(msg, peer, now)

    # -- peer binding -----------------------------------------------------------------------

    def bound_peers(self) -> dict[int, Hashable]:
        """Each vehicle's bound address by sysid."""
        return dict(self._peer_of)

    def conflicts(self) -> tuple[PeerConflict, ...]:
        """The other addresses claiming a bound vehicle's sysid (the last one per sysid)."""
        return tuple(self._conflict(s, c) for s, c in sorted(self._claims.items()))

    def _conflict(self, sysid: int, claim: _Claim) -> PeerConflict:
        return PeerConflict(
            sysid=sysid,
            bound=self._peer_of[sysid],
            claimant=claim.claimant,
            time=claim.first,
            frames=claim.frames,
            addresses=claim.addresses,
        )

    def accept_peer(self, sysid: int, peer: Hashable | None = None) -> PeerMoved | None:
        """The operator's decision: vehicle `sysid` is now at `peer` (default: the address claiming it)."""
        claim = self._claims.get(sysid)
        if peer is None:
            if claim is None:
                raise LinkError(f"no other address claims vehicle {sysid}", origin="accept_peer", sysid=sysid)
            peer = claim.claimant
        return self._bind(sysid, peer, self.now(), why="accepted by the operator")

    def _bind(self, sysid: int, peer: Hashable, now: float, why: str = "") -> PeerMoved | None:
        old = self._peer_of.get(sysid)
        self._peer_of[sysid] = peer
        self._addresses = tuple(dict.fromkeys(self._peer_of.values()))
        self._heard_at[sysid] = now
        self._claims.pop(sysid, None)
        if old is None or old == peer:
            return None
        moved = PeerMoved(sysid=sysid, old=old, new=peer, time=now, why=why)
        log.warning("vehicle %d moved from %s to %s (%s)", sysid, _addr(old), _addr(peer), why)
        if self._subscribers:
            self._publish(moved)
        return moved

    def _claimed(self, msg, sysid: int, peer: Hashable, now: float) -> bool:
        """A frame of a bound vehicle from another address: True if it moves the vehicle there."""
        quiet = now - self._heard_at.get(sysid, now)
        if msg._signed and quiet >= REBIND_QUIET and msg.get_type() == "HEARTBEAT" and msg.type != mavlink.MAV_TYPE_GCS:
            # Only a key holder can sign, and the shared stream table refuses replays from any address:
            # this is the vehicle itself, back from a reboot on a new source port.
            self._bind(
                sysid, peer, now, why=f"a signed heartbeat; {_addr(self._peer_of[sysid])} silent for {quiet:.1f} s"
            )
            return True
        claim = self._claims.get(sysid)
        if claim is None:
            claim = self._claims[sysid] = _Claim(claimant=peer, first=now)
            new_address = True
        else:
            new_address = claim.claimant != peer
            if new_address:
                claim.claimant, claim.addresses = peer, claim.addresses + 1
        claim.frames += 1
        if new_address and now - claim.reported >= CONFLICT_REPORT_EVERY:
            # a new address is reported at once, the next ones at most every CONFLICT_REPORT_EVERY seconds
            claim.reported = now
            conflict = self._conflict(sysid, claim)
            log.warning("%s", conflict.describe())
            if self._subscribers:
                self._publish(conflict)
        return False

    def _receive(self, msg, peer: Hashable, now: float) -> None:
        if self._tlog is not None:
            self._tlog.write(bytes(msg.get_msgbuf()), self._wall())
        sysid = msg.get_srcSystem()
        if (
            sysid == self.sysid
            or getattr(msg, "target_system", 0) not in (0, self.sysid)
            or getattr(msg, "target_component", 0) not in (0, self.compid)
        ):
            return
        bound = self._peer_of.get(sysid)
        if bound == peer:
            self._heard_at[sysid] = now
        elif bound is not None:
            if not self._claimed(msg, sysid, peer, now):
                return  # an impersonator, or the vehicle from a new address the operator has not accepted
        elif msg.get_type() == "HEARTBEAT" and msg.type != mavlink.MAV_TYPE_GCS:
            self._bind(sysid, peer, now)
        self._to_plan_numbers(msg, sysid)
        before = self.registry.get(sysid)
        events = self.registry.receive(msg, now)
        if events or msg.get_type() == "HEARTBEAT" or self.registry.get(sysid) is not before:
            self._changed.set()  # wakes wait_vehicle, wait_ready and wait_until
            for ev in events:
                if isinstance(ev, VehicleAppeared):
                    self._ask_streams(ev.state, now)
        compid = msg.get_srcComponent()
        if self._subscribers:  # no event objects per message when nobody listens (the upload hot path)
            self._publish(Received(sysid=sysid, compid=compid, msg=msg, time=now))
            for ev in events:
                self._publish(ev)
        if self._running:
            state = self.registry.get(sysid)
            for run in list(self._running):
                if run.sysid == sysid and (state is None or compid == state.compid):
                    self._apply(run, run.op.receive(msg, now))

    def _to_plan_numbers(self, msg, sysid: int) -> None:
        """A vehicle that is not sent the plan's first items (PX4: no home at 0) numbers its items from the
        plan's item `seq_offset`: its MISSION_CURRENT and MISSION_ITEM_REACHED are renumbered in place, so
        that everything above the link (registry, monitor, operations) speaks the plan's numbers."""
        kind = msg.get_type()
        if kind not in ("MISSION_CURRENT", "MISSION_ITEM_REACHED"):
            return
        state = self.registry.get(sysid)
        off = state.firmware.seq_offset if state is not None else 0
        if not off or msg.get_srcComponent() != state.compid:
            return
        if msg.seq != _NO_ITEM:
            msg.seq += off
        if kind == "MISSION_CURRENT" and getattr(msg, "total", _NO_ITEM) != _NO_ITEM:
            msg.total += off

    def bad_frames(self) -> int:
        """How many frames the decoder has thrown away (bad CRC, garbage, refused by signing)."""
        return self._decoder.stats.bad

    def signing_problem(self, sysid: int, *, since: int = 0) -> SigningRefused | None:
        """Why signing keeps vehicle `sysid` from us, if it does: its frames refused (more than `since` of
        them), or it signs and this link has no key (it then ignores our unsigned frames)."""
        rejected = self.signing.rejections(sysid)
        total = sum(c.frames for c in rejected.values())
        if total > since:
            why, count = max(rejected.items(), key=lambda kv: kv[1].frames)
            frm = f" from {_addr(count.peer)}" if count.peer is not None else ""
            if why is Rejection.UNSIGNED:
                return UnsignedFrames(
                    f"unsigned frames from vehicle {sysid} on a signed link: {count.frames} refused{frm} (this "
                    f"GCS signs with its key; the vehicle has none, or signing is off on it)",
                    origin="signing",
                    sysid=sysid,
                )
            if why is Rejection.BAD_SIGNATURE:
                what = "failed the MAVLink 2 signature check (is the signing key the vehicle's?)"
            elif why is Rejection.REPLAY:
                what = "were replays (no newer than the last frame of their stream, from any address)"
            else:
                what = (
                    "were a new stream more than a minute behind our clock (replays, or a vehicle whose "
                    "clock is behind)"
                )
            return SignatureRejected(
                f"signature rejected: {count.frames} frame(s) of vehicle {sysid}{frm} {what}",
                origin="signing",
                sysid=sysid,
            )
        if not self.signed and sysid in self.signing.signed_sysids:
            return UnsignedFrames(
                f"unsigned frames to a signed vehicle: vehicle {sysid} signs its frames (MAVLink 2 signing) and "
                "this GCS has no key, so it ignores ours; give --signing-key FILE or set ELAIA_SIGNING_KEY",
                origin="signing",
                sysid=sysid,
            )
        return None

    def _refused_total(self, sysid: int) -> int:
        return sum(c.frames for c in self.signing.rejections(sysid).values())

    # -- subscribers ------------------------------------------------------------------------

    def _publish(self, item) -> None:
        for queue in self._subscribers:
            if queue.maxsize == 0 or queue.qsize() < queue.maxsize:
                queue.put_nowait(item)
            else:
                self.events_dropped += 1  # a subscriber that stopped reading must not stall the link

    async def events(self, maxsize: int = 10000) -> AsyncIterator[Any]:
        """Every Received message, registry event and OperationEvent from now on (for the monitor).

        Use as `async with contextlib.aclosing(link.events()) as stream: async for ev in stream:`
        so that leaving the loop unsubscribes at once.
        """
        queue: asyncio.Queue = asyncio.Queue(maxsize)
        self._subscribers.add(queue)
        try:
            while True:
                yield await queue.get()
        finally:
            self._subscribers.discard(queue)

    # -- operations -------------------------------------------------------------------------

    def _apply(self, run: _Running, step: Step) -> None:
        for msg in step.send:
            self.send(msg, run.sysid)
        for ev in step.events:
            if self._subscribers:
                self._publish(OperationEvent(sysid=run.sysid, event=ev))
            if isinstance(ev, Progress) and run.progress is not None:
                run.progress(ev)
            elif isinstance(ev, Done) and not run.future.done():
                run.future.set_result(ev.value)
            elif isinstance(ev, Failed) and not run.future.done():
                run.future.set_result(ev)  # raised by run() as the matching LinkError

    async def _ticker(self) -> None:
        while True:
            await asyncio.sleep(_TICK)
            now = self.now()
            gone = self.transport is not None and self.transport.closed
            for run in list(self._running):
                if gone and not run.future.done():
                    why = f": {self.transport.error}" if self.transport.error else ""
                    run.future.set_exception(
                        LinkClosed(f"{self.transport.url} was closed{why}", origin=run.op.name, sysid=run.sysid)
                    )
                elif not gone:
                    self._apply(run, run.op.tick(now))

    async def _heartbeats(self) -> None:
        msg = mavlink.MAVLink_heartbeat_message(
            mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE, 3
        )
        while True:
            self.send(msg)
            now = self.now()
            for state in self.registry.vehicles():
                # a rebooted vehicle, or requests lost on the way, leave the monitor blind: ask again
                quiet = state.position is None or now - state.position.time > STREAMS_STALE
                if quiet and now - self._streams_asked.get(state.sysid, -1e9) > STREAMS_STALE:
                    self._ask_streams(state, now)
            await asyncio.sleep(self._heartbeat_interval)

    def _ask_streams(self, state: VehicleState, now: float) -> None:
        """Ask a vehicle for the telemetry the monitor reads (MAV_CMD_SET_MESSAGE_INTERVAL, no wait for acks)."""
        self._streams_asked[state.sysid] = now
        for msgid, hz in state.firmware.streams.items():
            self.send(
                mavlink.MAVLink_command_long_message(
                    state.sysid,
                    state.compid,
                    mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
                    0,
                    msgid,
                    1e6 / hz,
                    0,
                    0,
                    0,
                    0,
                    0,
                ),
                state.sysid,
            )

    def target(self, sysid: int) -> Target:
        """The autopilot component of a vehicle that has sent a heartbeat; VehicleNotFound otherwise."""
        state = self.registry.get(sysid)
        if state is None:
            raise VehicleNotFound(f"no heartbeat from vehicle {sysid} on {self.url}", origin="target", sysid=sysid)
        return Target(system=sysid, component=state.compid)

    async def run(
        self, sysid: int, op: Operation, *, progress: ProgressCallback | None = None, lock: str = "mission"
    ) -> Any:
        """Run one operation to its end; mission operations on one vehicle run one at a time."""
        key = (sysid, lock)
        async with self._locks.setdefault(key, asyncio.Lock()):
            if self.transport is None or self.transport.closed:
                raise LinkClosed(f"link {self.url} is closed", origin=op.name, sysid=sysid)
            run = _Running(sysid, op, self._loop.create_future(), progress)
            refused = self._refused_total(sysid)
            self._running.append(run)
            try:
                self._apply(run, op.start(self.now()))
                result = await run.future
            finally:
                self._running.remove(run)
        if isinstance(result, Failed):
            if result.kind == "timeout" and (problem := self.signing_problem(sysid, since=refused)) is not None:
                # "no MISSION_REQUEST" is what it looks like; signing is why: say so
                raise type(problem)(
                    f"{problem} ({result.message})", origin=result.op, sysid=sysid, result=result.result
                )
            _raise_for(result, sysid)
        return result

    async def wait_vehicle(self, sysid: int, timeout: float = 10.0) -> VehicleState:
        """Wait for a vehicle's heartbeat; VehicleNotFound after `timeout` seconds."""
        if not await self.wait_until(lambda: self.registry.get(sysid) is not None, timeout):
            problem = self.signing_problem(sysid)
            if problem is not None:
                raise type(problem)(
                    f"{problem}; nothing else heard from it on {self.url} within {timeout:g} s",
                    origin="wait_vehicle",
                    sysid=sysid,
                )
            raise VehicleNotFound(
                f"no heartbeat from vehicle {sysid} on {self.url} within {timeout:g} s",
                origin="wait_vehicle",
                sysid=sysid,
            )
        return self.registry.get(sysid)

    async def wait_until(self, pred: Callable[[], bool], timeout: float) -> bool:
        """Wait, on what this link hears, until `pred()` holds; False after `timeout` seconds of the link's clock."""
        deadline = self.now() + timeout
        while not pred():
            left = deadline - self.now()
            if left <= 0:
                return False
            self._changed.clear()
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._changed.wait(), left)
        return True

    def firmware(self, sysid: int) -> Firmware:
        """The firmware of a vehicle, from its heartbeat (the spec's generic one before it is heard)."""
        state = self.registry.get(sysid)
        return state.firmware if state is not None else GENERIC

    async def wait_ready(self, sysid: int, timeout: float = 30.0) -> VehicleState:
        """Wait for a vehicle's heartbeat and for it to leave BOOT/CALIBRATING (VehicleNotFound after `timeout`)."""
        deadline = self.now() + timeout
        state = await self.wait_vehicle(sysid, timeout)
        if not await self.wait_until(lambda: not self.registry.get(sysid).booting, deadline - self.now()):
            raise VehicleNotFound(
                f"vehicle {sysid} on {self.url} still booting after {timeout:g} s "
                f"(system_status {self.registry.get(sysid).system_status})",
                origin="wait_ready",
                sysid=sysid,
            )
        return self.registry.get(sysid) or state

    async def upload(
        self,
        sysid: int,
        items: Sequence[MissionItem],
        *,
        progress: ProgressCallback | None = None,
        mission_type: int = mavlink.MAV_MISSION_TYPE_MISSION,
        boot_wait: float = BOOT_WAIT,
    ) -> proto.TransferStats:
        """Upload a whole mission (items numbered from 0), as the vehicle's firmware takes it.

        A vehicle that is still booting is waited for, and its NO_SPACE "Only 0 items are supported"
        (ArduPilot's answer until its mission store is up) retried for up to `boot_wait` seconds.
        """
        return await self._send_items(sysid, items, progress, mission_type, partial=False, boot_wait=boot_wait)

    async def write_partial(
        self,
        sysid: int,
        items: Sequence[MissionItem],
        *,
        progress: ProgressCallback | None = None,
        mission_type: int = mavlink.MAV_MISSION_TYPE_MISSION,
        boot_wait: float = BOOT_WAIT,
    ) -> proto.TransferStats:
        """Replace items first..last of the vehicle's mission (MISSION_WRITE_PARTIAL_LIST)."""
        return await self._send_items(sysid, items, progress, mission_type, partial=True, boot_wait=boot_wait)

    async def _send_items(
        self,
        sysid: int,
        items: Sequence[MissionItem],
        progress: ProgressCallback | None,
        mission_type: int,
        *,
        partial: bool,
        boot_wait: float,
    ) -> proto.TransferStats:
        give_up = self.now() + boot_wait
        await self.wait_ready(sysid, timeout=max(boot_wait, 0.1))
        fw = self.firmware(sysid)
        if partial and not fw.partial_writes:
            raise LinkError(
                f"vehicle {sysid} ({fw.name}) takes no partial mission writes: upload it whole",
                origin="upload",
                sysid=sysid,
            )
        if mission_type == mavlink.MAV_MISSION_TYPE_MISSION:
            for it in items:
                why = fw.refusal(it) if it.seq >= fw.seq_offset else None
                if why is not None:
                    serves = f", serves {it.ref}" if it.ref else ""
                    raise MissionRejected(
                        f"vehicle {sysid} would refuse item {it.seq} ({it.command_name}"
                        f"{serves}): {why}; nothing was sent, it keeps its mission",
                        origin="upload",
                        sysid=sysid,
                        result="MAV_MISSION_UNSUPPORTED",
                    )
            items = _to_vehicle(items, fw.seq_offset)
        while True:
            fw = self.firmware(sysid)
            op = self._mission_op(
                lambda t, fw=fw: proto.Upload(
                    items,
                    target=t,
                    timeouts=self.timeouts,
                    mission_type=mission_type,
                    partial=partial,
                    firmware=fw,
                ),
                sysid,
                "upload",
            )
            try:
                return await self.run(sysid, op, progress=progress)
            except MissionRejected as e:
                if not _store_not_up(e.result, op.said) or self.now() >= give_up:
                    raise
            await asyncio.sleep(_BOOT_RETRY)

    def _mission_op(self, build, sysid: int, origin: str):
        try:
            return build(self.target(sysid))
        except ValueError as e:
            raise LinkError(f"vehicle {sysid}: cannot {origin}: {e}", origin=origin, sysid=sysid) from None

    async def download(
        self,
        sysid: int,
        *,
        progress: ProgressCallback | None = None,
        mission_type: int = mavlink.MAV_MISSION_TYPE_MISSION,
    ) -> tuple[MissionItem, ...]:
        """Read the vehicle's mission back."""
        op = proto.Download(target=self.target(sysid), timeouts=self.timeouts, mission_type=mission_type)
        got = await self.run(sysid, op, progress=progress)
        off = self.firmware(sysid).seq_offset if mission_type == mavlink.MAV_MISSION_TYPE_MISSION else 0
        return tuple(it.with_seq(it.seq + off) for it in got) if off else got

    def mismatch(self, sysid: int, items: Sequence[MissionItem], got: Sequence[MissionItem]) -> str | None:
        """Why a read-back mission `got` is not `items` as the vehicle's firmware keeps them; None if it is."""
        fw = self.firmware(sysid)
        if items and items[0].mission_type == mavlink.MAV_MISSION_TYPE_MISSION and fw.seq_offset:
            items = [it for it in items if it.seq >= fw.seq_offset]  # not sent (PX4: the plan's home)
        if len(got) != len(items):
            return f"vehicle {sysid} holds {len(got)} items, {len(items)} were uploaded"
        for want, have in zip(items, got, strict=True):
            if fw.home_at_item0 and want.seq == 0 and want.mission_type == mavlink.MAV_MISSION_TYPE_MISSION:
                continue  # the vehicle's home
            diff = differences(fw, want, have)
            if diff:
                return (
                    f"vehicle {sysid} item {want.seq} differs ({', '.join(diff)}): uploaded "
                    f"{want.command_name}, read back {have.command_name}"
                )
        return None

    async def verify(
        self, sysid: int, items: Sequence[MissionItem], *, progress: ProgressCallback | None = None
    ) -> tuple[MissionItem, ...]:
        """Download and compare with `items` as the vehicle's firmware keeps them; VerifyFailed on a difference.

        ArduPilot keeps its home in item 0, so item 0 is not compared there.
        """
        mission_type = items[0].mission_type if items else mavlink.MAV_MISSION_TYPE_MISSION
        got = await self.download(sysid, progress=progress, mission_type=mission_type)
        why = self.mismatch(sysid, items, got)
        if why is not None:
            raise VerifyFailed(why, origin="verify", sysid=sysid)
        return got

    async def clear(self, sysid: int, *, mission_type: int = mavlink.MAV_MISSION_TYPE_MISSION) -> None:
        """Delete the vehicle's mission (MISSION_CLEAR_ALL)."""
        await self.run(sysid, proto.Clear(target=self.target(sysid), timeouts=self.timeouts, mission_type=mission_type))

    async def command(self, sysid: int, command: int, *params: float) -> str:
        """Send a COMMAND_LONG and wait for its ACCEPTED ack; CommandRejected/TransferTimeout otherwise."""
        return await self.run(
            sysid,
            cmd.Command(
                command,
                params,
                target=self.target(sysid),
                timeouts=self.timeouts,
                reason_wait=self.firmware(sysid).reason_wait,
            ),
            lock="command",
        )

    async def set_current(self, sysid: int, seq: int) -> None:
        """Make `seq` (the plan's number) the current mission item, confirmed by MISSION_CURRENT."""
        state = self.registry.get(sysid)
        await self.run(
            sysid,
            cmd.SetCurrent(
                seq,
                target=self.target(sysid),
                timeouts=self.timeouts,
                offset=self.firmware(sysid).seq_offset,
                before=state.current_seq if state is not None else None,
            ),
            lock="command",
        )

    async def jump(self, sysid: int, seq: int) -> None:
        """Make `seq` (the plan's number) current, acknowledged: MAV_CMD_DO_SET_MISSION_CURRENT, falling back
        to MISSION_SET_CURRENT where that command is unsupported. Past a hold the next item is often a DO
        command (camera, relay) the autopilot runs at once, so MISSION_CURRENT may never show it."""
        try:
            await self.command(sysid, mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, seq - self.firmware(sysid).seq_offset, 0)
        except CommandRejected as e:
            if e.result != "MAV_RESULT_UNSUPPORTED":
                raise
            await self.set_current(sysid, seq)

    async def start_mission(self, sysid: int, first: int = 0, last: int = 0) -> None:
        """MAV_CMD_MISSION_START (the vehicle must be armed, in AUTO for ArduPilot); first/last: the vehicle's numbers."""
        await self.command(sysid, mavlink.MAV_CMD_MISSION_START, first, last)

    async def pause(self, sysid: int) -> None:
        """Hold the vehicle where it is (MAV_CMD_DO_PAUSE_CONTINUE 0)."""
        await self.command(sysid, mavlink.MAV_CMD_DO_PAUSE_CONTINUE, 0)

    async def resume(self, sysid: int) -> None:
        """Continue the mission after a pause (MAV_CMD_DO_PAUSE_CONTINUE 1)."""
        await self.command(sysid, mavlink.MAV_CMD_DO_PAUSE_CONTINUE, 1)

    async def arm(self, sysid: int, *, force: bool = False) -> int:
        """Arm, retrying refusals up to `timeouts.arm_timeout`; returns the attempts it took."""
        op = cmd.Arm(True, target=self.target(sysid), timeouts=self.timeouts, force=force)
        await self.run(sysid, op, lock="command")
        return op.attempts

    async def disarm(self, sysid: int, *, force: bool = False) -> int:
        """Disarm (same retry rules as `arm`)."""
        op = cmd.Arm(False, target=self.target(sysid), timeouts=self.timeouts, force=force)
        await self.run(sysid, op, lock="command")
        return op.attempts

    async def set_mode(self, sysid: int, mode: str | int) -> None:
        """Switch to a mode by the firmware's name, the GCS's (ArduPilot's) name for its role, or custom_mode
        number; confirmed by heartbeat."""
        target = self.target(sysid)
        state = self.registry.get(sysid)
        fw, kind = state.firmware, state.kind

        def name_of(number: int) -> str:
            return fw.mode_name(kind, number)

        if isinstance(mode, int):
            number, label = mode, name_of(mode)
        else:
            number, label = fw.mode_number(kind, mode), mode.upper()
            if number is None:
                raise CommandRejected(
                    f"vehicle {sysid} ({state.kind}, {state.autopilot_name}) has no mode {mode!r}",
                    origin="set_mode",
                    sysid=sysid,
                )
        await self.run(
            sysid,
            cmd.SetMode(
                number,
                target=target,
                timeouts=self.timeouts,
                label=label,
                mode_name=name_of,
                params=fw.set_mode_params(number),
                reason_wait=fw.reason_wait,
            ),
            lock="command",
        )


def _to_vehicle(items: Sequence[MissionItem], offset: int) -> Sequence[MissionItem]:
    """The plan's items as a vehicle numbers them: the first `offset` not sent, the others moved down."""
    return [it.with_seq(it.seq - offset) for it in items if it.seq >= offset] if offset else items


@contextlib.asynccontextmanager
async def open_link(
    url: str,
    *,
    timeouts: ProtocolTimeouts | None = None,
    signing_key: SigningKey | None = None,
    allow_unsigned: bool = False,
    signing: SigningState | None = None,
    tlog: str | None = None,
    sysid: int = GCS_SYSID,
    compid: int = GCS_COMPID,
    heartbeat_interval: float | None = 1.0,
    wall_clock: Callable[[], float] = time.time,
) -> AsyncIterator[Link]:
    """Open a link on a URL (udpin://, udpout://, tcp://, serial://) and close it on exit."""
    link = Link(
        lambda receiver: open_transport(url, receiver),
        timeouts=timeouts,
        signing_key=signing_key,
        allow_unsigned=allow_unsigned,
        signing=signing,
        tlog=tlog,
        sysid=sysid,
        compid=compid,
        heartbeat_interval=heartbeat_interval,
        wall_clock=wall_clock,
    )
    await link.open()
    try:
        yield link
    finally:
        await link.close()
