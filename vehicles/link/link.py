"""The `Link` facade: one transport, the GCS identity and the codec, holding one object per concern, as
MAVSDK's `System` does:

- `link.mission`: upload, write_partial, download, verify, mismatch, clear, start, pause, resume, set_current, jump
- `link.command`: send (a COMMAND_LONG), arm, disarm, set_mode
- `link.params`: read, get, set, list (the PARAM protocol)
- `link.vehicles`: wait, wait_ready, wait_until, firmware, target
- `link.peers`: bound, conflicts, accept (who may speak for a vehicle)
- `link.registry`: what each vehicle has said (heartbeat, position, texts...)
- `link.streams`: our heartbeat, the vehicles' telemetry requests
- `link.operations`: the sans-IO operations in flight (`run` one of your own)
- `link.events()`: every message, registry event and operation event from now on

async with open_link("udpin://127.0.0.1:14550") as link:
    await link.vehicles.wait(1, timeout=10)
    await link.mission.upload(1, items, progress=print)
    await link.mission.verify(1, items)
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from collections.abc import AsyncGenerator, AsyncIterator, Callable, Collection, Hashable
from typing import Any

from vehicles.link.codec import GCS_COMPID, GCS_SYSID, Decoder, Encoder
from vehicles.link.command_calls import CommandCalls
from vehicles.link.events import Received
from vehicles.link.mission_calls import MissionCalls
from vehicles.link.operations import Operations
from vehicles.link.param_calls import ParamCalls
from vehicles.link.peers import Peers
from vehicles.link.protocol import ProtocolTimeouts
from vehicles.link.registry import Registry, VehicleAppeared
from vehicles.link.signing import SigningKey, SigningState
from vehicles.link.streams import Streams
from vehicles.link.subscribers import Subscribers
from vehicles.link.tlog import TlogWriter
from vehicles.link.transport import Transport, open_transport
from vehicles.link.waits import Vehicles

__all__ = ["Link", "open_link"]

_TICK = 0.02  # seconds between timeout checks: well under the 250 ms item timeout
_NO_ITEM = 65535  # MISSION_CURRENT's seq/total for "no mission" (uint16 -1)
log = logging.getLogger("vehicles.link")


class Link:
    """A MAVLink link to any number of vehicles, routed by sysid; see `open_link`.

    It owns the bytes (transport, codec, tlog) and routes what it hears to the objects it holds; each of those
    owns its state and is given only the ports it needs (send, clock, registry, subscribers)."""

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
        serve: Collection[int] | None = None,
    ) -> None:
        """`signing`: a signing state shared with other links (one stream table for all: a frame replayed
        onto another link is refused too); else one is made for `signing_key` (None: no signing). `serve`: the
        sysids spoken to (a mission's); any other sysid's frames are dropped and it is sent nothing (None:
        every sysid that heartbeats is served)."""
        self._transport_factory = transport_factory
        self.timeouts = timeouts or ProtocolTimeouts()
        self.sysid, self.compid = sysid, compid
        self._wall, self._clock = wall_clock, clock  # wall time for tlog/signing stamps, monotonic for timeouts
        self.signing = (
            signing
            if signing is not None
            else SigningState(signing_key, allow_unsigned=allow_unsigned, wall_clock=wall_clock)
        )
        self._encoder = Encoder(sysid=sysid, compid=compid, signing=self.signing)
        # One decoder for every peer: a datagram holds whole frames and the signing streams live in the
        # shared state, so nothing is kept per address (the stream transports have one peer anyway).
        self._decoder = Decoder(signing=self.signing, allow_unsigned=allow_unsigned)
        self._datagram = False
        self.frames_sent = 0  # datagrams/writes handed to the transport (the heartbeat-rate measurement)
        self._tlog_path = tlog
        self._tlog: TlogWriter | None = None
        self._tasks: list[asyncio.Task] = []
        self.transport: Transport | None = None
        # called with every decoded frame a vehicle sends, whoever it is for (`gcs run --out` forwards them)
        self.taps: list[Callable[[Any], None]] = []
        self.subscribers = Subscribers()
        self.registry = Registry(own_sysid=sysid)
        self.peers = Peers(clock=clock, publish=self.subscribers.publish, serve=serve)
        self.streams = Streams(send=self.send, clock=clock, registry=self.registry, interval=heartbeat_interval)
        self.vehicles = Vehicles(
            registry=self.registry,
            clock=clock,
            url=lambda: self.url,
            signing=self.signing,
            strangers=lambda: (s.sysid for s in self.peers.strangers()),
        )
        self.operations = Operations(
            send=self.send, subscribers=self.subscribers, clock=clock, closed=self._closed, signing=self.signing
        )
        self.command = CommandCalls(operations=self.operations, vehicles=self.vehicles, timeouts=self.timeouts)
        self.params = ParamCalls(operations=self.operations, vehicles=self.vehicles, timeouts=self.timeouts)
        self.mission = MissionCalls(
            operations=self.operations,
            vehicles=self.vehicles,
            command=self.command,
            timeouts=self.timeouts,
            clock=clock,
        )

    @property
    def url(self) -> str:
        return str(self.transport.url) if self.transport is not None else "(not open)"

    def __repr__(self) -> str:
        return f"Link({self.url}, signing={'on' if self.signed else 'off'}, vehicles={len(self.registry.vehicles())})"

    @property
    def signed(self) -> bool:
        """True when this link signs its frames and checks the vehicles'."""
        return self.signing.enabled

    # -- life cycle -------------------------------------------------------------------------

    async def open(self) -> Link:
        loop = asyncio.get_running_loop()
        if self._tlog_path:
            self._tlog = TlogWriter(self._tlog_path)  # first: a bad tlog path must not leak a socket
        try:
            self.transport = await self._transport_factory(self._on_bytes)
        except BaseException:
            if self._tlog is not None:
                self._tlog.close()
            raise
        self._datagram = self.transport.datagram
        self._tasks.append(loop.create_task(self._ticker()))
        if self.streams.interval:
            self._tasks.append(loop.create_task(self.streams.heartbeats()))
        return self

    async def close(self) -> None:
        for task in self._tasks:
            task.cancel()
        for task in self._tasks:
            with contextlib.suppress(asyncio.CancelledError):
                await task
        self._tasks.clear()
        self.operations.abort("the link was closed")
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

    def _closed(self) -> str | None:
        """Why no operation can start (None: the link is open)."""
        if self.transport is None or self.transport.closed:
            return f"link {self.url} is closed"
        return None

    async def _ticker(self) -> None:
        while True:
            await asyncio.sleep(_TICK)
            transport = self.transport
            if transport is not None and transport.closed:
                why = f": {transport.error}" if transport.error else ""
                self.operations.abort(f"{transport.url} was closed{why}")
            else:
                self.operations.tick(self.now())

    def events(self, maxsize: int = 10000) -> AsyncGenerator[Any, None]:
        """Every Received message, registry event and OperationEvent from now on (for the monitor).

        Use as `async with contextlib.aclosing(link.events()) as stream: async for ev in stream:`
        so that leaving the loop unsubscribes at once.
        """
        return self.subscribers.stream(maxsize)

    def bad_frames(self) -> int:
        """How many frames the decoder has thrown away (bad CRC, garbage, refused by signing)."""
        return self._decoder.stats.bad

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
        peer = self.peers.address(sysid) if sysid is not None else None
        for p in (peer,) if peer is not None else self.peers.addresses:
            transport.send(frame, p)
            self.frames_sent += 1

    def _on_bytes(self, data: bytes, peer: Hashable) -> None:
        now = self._clock()
        for msg in self._decoder.feed(data, datagram=self._datagram, peer=peer):
            self._receive(msg, peer, now)

    def _receive(self, msg, peer: Hashable, now: float) -> None:
        if self._tlog is not None:
            self._tlog.write(bytes(msg.get_msgbuf()), self._wall())
        for tap in self.taps:
            tap(msg)
        sysid = msg.get_srcSystem()
        if (
            sysid == self.sysid
            or getattr(msg, "target_system", 0) not in (0, self.sysid)
            or getattr(msg, "target_component", 0) not in (0, self.compid)
        ):
            return
        if not self.peers.admit(msg, sysid, peer, now):
            return  # an impersonator, or the vehicle from a new address the operator has not accepted
        self._to_plan_numbers(msg, sysid)
        before = self.registry.get(sysid)
        events = self.registry.receive(msg, now)
        if events or msg.get_type() == "HEARTBEAT" or self.registry.get(sysid) is not before:
            self.vehicles.changed()  # wakes the waits
            for ev in events:
                if isinstance(ev, VehicleAppeared):
                    self.streams.ask(ev.state, now)
        compid = msg.get_srcComponent()
        if self.subscribers:  # no event objects per message when nobody listens (the upload hot path)
            self.subscribers.publish(Received(sysid=sysid, compid=compid, msg=msg, time=now))
            for ev in events:
                self.subscribers.publish(ev)
        if self.operations.running:
            state = self.registry.get(sysid)
            if state is None or compid == state.compid:
                self.operations.receive(sysid, msg, now)

    def _to_plan_numbers(self, msg, sysid: int) -> None:
        """A vehicle that is not sent the plan's first items (PX4: no home at 0) numbers its items from the
        plan's item `seq_offset`: its MISSION_CURRENT and MISSION_ITEM_REACHED are renumbered in place, so
        that everything above the link (registry, monitor, operations) speaks the plan's numbers."""
        kind = msg.get_type()
        if kind not in ("MISSION_CURRENT", "MISSION_ITEM_REACHED"):
            return
        state = self.registry.get(sysid)
        off = state.firmware.seq_offset if state is not None else 0
        if state is None or not off or msg.get_srcComponent() != state.compid:
            return
        if msg.seq != _NO_ITEM:
            msg.seq += off
        if kind == "MISSION_CURRENT" and getattr(msg, "total", _NO_ITEM) != _NO_ITEM:
            msg.total += off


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
    serve: Collection[int] | None = None,
) -> AsyncIterator[Link]:
    """Open a link on a URL (udpin://, udpout://, tcp://, tcpin://, serial://, or pymavlink's forms) and close
    it on exit; `connect_wait`: seconds a tcp:// link retries a vehicle not listening yet (not booted); `serve`:
    the sysids spoken to (see `Link`)."""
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
        serve=serve,
    )
    await link.open()
    try:
        yield link
    finally:
        await link.close()
