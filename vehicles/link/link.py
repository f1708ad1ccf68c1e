"""The `Link` facade: one transport, the GCS identity, the vehicle registry and protocol operations.

    async with open_link("udpin://127.0.0.1:14550") as link:
        await link.wait_vehicle(1, timeout=10)
        await link.upload(1, items, progress=print)
        await link.verify(1, items)
"""

from __future__ import annotations

import asyncio
import contextlib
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
    TransferTimeout,
    VehicleNotFound,
    VerifyFailed,
)
from vehicles.link.protocol import Done, Failed, Operation, Progress, ProtocolTimeouts, Step, Target
from vehicles.link.registry import Registry, VehicleAppeared, VehicleState
from vehicles.link.signing import SigningKey
from vehicles.link.tlog import TlogWriter
from vehicles.link.transport import Transport, open_transport

ProgressCallback = Callable[[Progress], None]
_TICK = 0.02  # seconds between timeout checks: well under the 250 ms item timeout
STREAMS_STALE = 3.0  # seconds without a position before the telemetry streams are asked for again
BOOT_WAIT = 30.0  # seconds a booting vehicle's mission store is waited for
_BOOT_RETRY = 0.5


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

    def __init__(self, transport_factory: Callable[..., Any], *, timeouts: ProtocolTimeouts | None = None,
                 signing_key: SigningKey | None = None, allow_unsigned: bool = False,
                 tlog: str | None = None, sysid: int = GCS_SYSID, compid: int = GCS_COMPID,
                 heartbeat_interval: float | None = 1.0, wall_clock: Callable[[], float] = time.time,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self._transport_factory = transport_factory
        self.timeouts = timeouts or ProtocolTimeouts()
        self.sysid, self.compid = sysid, compid
        self._key, self._allow_unsigned = signing_key, allow_unsigned
        self._wall, self._clock = wall_clock, clock  # wall time for tlog/signing stamps, monotonic for timeouts
        self._encoder = Encoder(sysid=sysid, compid=compid, key=signing_key, wall_time=wall_clock())
        self._decoders: dict[Hashable, Decoder] = {}
        self._peer_of: dict[int, Hashable] = {}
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
        """Send one message to a vehicle's peer (every peer when sysid is None or unknown)."""
        frame = self._encoder.encode(msg)
        if self._tlog is not None:
            self._tlog.write(frame, self._wall())
        if self.transport is not None:
            self.transport.send(frame, self._peer_of.get(sysid) if sysid is not None else None)

    def _on_bytes(self, data: bytes, peer: Hashable) -> None:
        decoder = self._decoders.get(peer)
        if decoder is None:
            decoder = self._decoders[peer] = Decoder(key=self._key, allow_unsigned=self._allow_unsigned,
                                                     wall_time=self._wall())
        now = self._clock()
        datagram = self.transport.datagram if self.transport is not None else False
        for msg in decoder.feed(data, datagram=datagram):
            self._receive(msg, peer, now)

    def _receive(self, msg, peer: Hashable, now: float) -> None:
        if self._tlog is not None:
            self._tlog.write(bytes(msg.get_msgbuf()), self._wall())
        sysid = msg.get_srcSystem()
        if sysid == self.sysid or getattr(msg, "target_system", 0) not in (0, self.sysid) \
                or getattr(msg, "target_component", 0) not in (0, self.compid):
            return
        self._peer_of[sysid] = peer
        events = self.registry.receive(msg, now)
        if events or msg.get_type() == "HEARTBEAT":
            self._changed.set()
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

    def bad_frames(self) -> int:
        """How many frames the decoders have thrown away (bad CRC, garbage, bad signature)."""
        return sum(d.stats.bad for d in self._decoders.values())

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
                    run.future.set_exception(LinkClosed(f"{self.transport.url} was closed{why}",
                                                        origin=run.op.name, sysid=run.sysid))
                elif not gone:
                    self._apply(run, run.op.tick(now))

    async def _heartbeats(self) -> None:
        msg = mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID,
                                                0, 0, mavlink.MAV_STATE_ACTIVE, 3)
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

    async def run(self, sysid: int, op: Operation, *, progress: ProgressCallback | None = None,
                  lock: str = "mission") -> Any:
        """Run one operation to its end; mission operations on one vehicle run one at a time."""
        key = (sysid, lock)
        async with self._locks.setdefault(key, asyncio.Lock()):
            if self.transport is None or self.transport.closed:
                raise LinkClosed(f"link {self.url} is closed", origin=op.name, sysid=sysid)
            run = _Running(sysid, op, self._loop.create_future(), progress)
            self._running.append(run)
            try:
                self._apply(run, op.start(self.now()))
                result = await run.future
            finally:
                self._running.remove(run)
        if isinstance(result, Failed):
            _raise_for(result, sysid)
        return result

    async def wait_vehicle(self, sysid: int, timeout: float = 10.0) -> VehicleState:
        """Wait for a vehicle's heartbeat; VehicleNotFound after `timeout` seconds."""
        deadline = self.now() + timeout
        while (state := self.registry.get(sysid)) is None:
            left = deadline - self.now()
            if left <= 0:
                raise VehicleNotFound(f"no heartbeat from vehicle {sysid} on {self.url} "
                                      f"within {timeout:g} s", origin="wait_vehicle", sysid=sysid)
            self._changed.clear()
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._changed.wait(), left)
        return state

    def firmware(self, sysid: int) -> Firmware:
        """The firmware of a vehicle, from its heartbeat (the spec's generic one before it is heard)."""
        state = self.registry.get(sysid)
        return state.firmware if state is not None else GENERIC

    async def wait_ready(self, sysid: int, timeout: float = 30.0) -> VehicleState:
        """Wait for a vehicle's heartbeat and for it to leave BOOT/CALIBRATING (VehicleNotFound after `timeout`)."""
        deadline = self.now() + timeout
        state = await self.wait_vehicle(sysid, timeout)
        while state.booting:
            left = deadline - self.now()
            if left <= 0:
                raise VehicleNotFound(
                    f"vehicle {sysid} on {self.url} still booting after {timeout:g} s "
                    f"(system_status {state.system_status})",
                    origin="wait_ready",
                    sysid=sysid,
                )
            self._changed.clear()
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._changed.wait(), left)
            state = self.registry.get(sysid) or state
        return state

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
        return await self._send_items(
            sysid, items, progress, mission_type, partial=False, boot_wait=boot_wait
        )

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
        return await self._send_items(
            sysid, items, progress, mission_type, partial=True, boot_wait=boot_wait
        )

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

    async def download(self, sysid: int, *, progress: ProgressCallback | None = None,
                       mission_type: int = mavlink.MAV_MISSION_TYPE_MISSION) -> tuple[MissionItem, ...]:
        """Read the vehicle's mission back."""
        op = proto.Download(target=self.target(sysid), timeouts=self.timeouts, mission_type=mission_type)
        return await self.run(sysid, op, progress=progress)

    def mismatch(
        self, sysid: int, items: Sequence[MissionItem], got: Sequence[MissionItem]
    ) -> str | None:
        """Why a read-back mission `got` is not `items` as the vehicle's firmware keeps them; None if it is."""
        fw = self.firmware(sysid)
        if len(got) != len(items):
            return f"vehicle {sysid} holds {len(got)} items, {len(items)} were uploaded"
        for want, have in zip(items, got, strict=True):
            if (
                fw.home_at_item0
                and want.seq == 0
                and want.mission_type == mavlink.MAV_MISSION_TYPE_MISSION
            ):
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
        await self.run(sysid, proto.Clear(target=self.target(sysid), timeouts=self.timeouts,
                                          mission_type=mission_type))

    async def command(self, sysid: int, command: int, *params: float) -> str:
        """Send a COMMAND_LONG and wait for its ACCEPTED ack; CommandRejected/TransferTimeout otherwise."""
        return await self.run(sysid, cmd.Command(command, params, target=self.target(sysid),
                                                 timeouts=self.timeouts), lock="command")

    async def set_current(self, sysid: int, seq: int) -> None:
        """Make `seq` the current mission item, confirmed by MISSION_CURRENT."""
        await self.run(sysid, cmd.SetCurrent(seq, target=self.target(sysid), timeouts=self.timeouts),
                       lock="command")

    async def start_mission(self, sysid: int, first: int = 0, last: int = 0) -> None:
        """MAV_CMD_MISSION_START (the vehicle must be armed, in AUTO for ArduPilot)."""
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
        """Switch to an ArduPilot mode by name (or custom_mode number), confirmed by heartbeat."""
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
                raise CommandRejected(f"vehicle {sysid} ({state.kind}, {state.autopilot_name}) has no mode {mode!r}",
                                      origin="set_mode", sysid=sysid)
        await self.run(sysid, cmd.SetMode(number, target=target, timeouts=self.timeouts, label=label,
                                          mode_name=name_of), lock="command")


@contextlib.asynccontextmanager
async def open_link(url: str, *, timeouts: ProtocolTimeouts | None = None, signing_key: SigningKey | None = None,
                    allow_unsigned: bool = False, tlog: str | None = None, sysid: int = GCS_SYSID,
                    compid: int = GCS_COMPID, heartbeat_interval: float | None = 1.0) -> AsyncIterator[Link]:
    """Open a link on a URL (udpin://, udpout://, tcp://, serial://) and close it on exit."""
    link = Link(lambda receiver: open_transport(url, receiver), timeouts=timeouts, signing_key=signing_key,
                allow_unsigned=allow_unsigned, tlog=tlog, sysid=sysid, compid=compid,
                heartbeat_interval=heartbeat_interval)
    await link.open()
    try:
        yield link
    finally:
        await link.close()
