"""The `Link` facade: one transport, the GCS identity, the vehicle registry and protocol operations.

`Link` is one class for its users and a few modules for its readers: this one (bytes in and out, the
registry, subscribers, running operations, waits), `peers` (who may speak for a vehicle), `keepalive` (our
heartbeat, the vehicles' streams), `events` (what subscribers get), `mission_calls` and `command_calls`
(the operations, each a few lines over the sans-IO protocols).

async with open_link("udpin://127.0.0.1:14550") as link:
    await link.wait_vehicle(1, timeout=10)
    await link.upload(1, items, progress=print)
    await link.verify(1, items)
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from collections.abc import AsyncIterator, Callable, Hashable
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from vehicles.firmware import GENERIC, Firmware
from vehicles.link.codec import GCS_COMPID, GCS_SYSID, Decoder, Encoder
from vehicles.link.command_calls import CommandCalls
from vehicles.link.errors import LinkClosed, VehicleNotFound
from vehicles.link.events import OperationEvent, Received, _raise_for
from vehicles.link.keepalive import KeepAlive
from vehicles.link.mission_calls import MissionCalls, ProgressCallback
from vehicles.link.peers import PeerTrust, _Claim
from vehicles.link.protocol import Done, Failed, Operation, Progress, ProtocolTimeouts, Step, Target
from vehicles.link.registry import Registry, VehicleAppeared, VehicleState
from vehicles.link.signing import SigningKey, SigningState
from vehicles.link.tlog import TlogWriter
from vehicles.link.transport import Transport, open_transport

__all__ = ["Link", "open_link"]

_TICK = 0.02  # seconds between timeout checks: well under the 250 ms item timeout
_NO_ITEM = 65535  # MISSION_CURRENT's seq/total for "no mission" (uint16 -1)
log = logging.getLogger("vehicles.link")


class _Running:
    def __init__(self, sysid: int, op: Operation, future: asyncio.Future, progress: ProgressCallback | None):
        self.sysid, self.op, self.future, self.progress = sysid, op, future, progress


class Link(PeerTrust, KeepAlive, MissionCalls, CommandCalls):
    """A MAVLink link to any number of vehicles, routed by sysid; see `open_link`.

    About 50 public and private methods in all, on purpose: one object owns the socket, the registry and
    every operation in flight; the mixins only keep each concern in a file of its own.
    """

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
            others = [v.sysid for v in self.registry.vehicles() if v.mav_type != mavlink.MAV_TYPE_GCS]
            heard = (
                f"; vehicle{'s' if len(others) > 1 else ''} {', '.join(map(str, others))} "
                f"heartbeat{'' if len(others) > 1 else 's'} on this link: is sysid {sysid} right?"
                if others
                else ""
            )
            raise VehicleNotFound(
                f"no heartbeat from vehicle {sysid} on {self.url} within {timeout:g} s{heard}",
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
    connect_wait: float | None = None,
) -> AsyncIterator[Link]:
    """Open a link on a URL (udpin://, udpout://, tcp://, tcpin://, serial://, or pymavlink's forms) and close
    it on exit; `connect_wait`: seconds a tcp:// link retries a vehicle not listening yet (not booted)."""
    link = Link(
        lambda receiver: open_transport(url, receiver, connect_wait=connect_wait),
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
