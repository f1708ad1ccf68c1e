"""A tiny GCS-side MAVLink peer over UDP on the pymavlink codec, for tests and scripts.

async with await MavPeer.bind() as gcs:    # a GCS listening on 127.0.0.1:<port>
    fleet = StubFleet(..., link=f"udpin://127.0.0.1:{gcs.port}")
    hb = await gcs.recv("HEARTBEAT", lambda m: m.get_srcSystem() == 1)
    gcs.ask(1, "GLOBAL_POSITION_INT", "MISSION_CURRENT")  # nothing else comes unasked
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections.abc import Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_stub.transport import Encoder, make_parser


class MavPeer(asyncio.DatagramProtocol):
    """Sends as (sysid, compid) and keeps every decoded message it receives."""

    def __init__(
        self, *, sysid: int = 255, compid: int = 190, key: bytes | None = None, remote: tuple[str, int] | None = None
    ) -> None:
        self._enc = Encoder(sysid, compid, key)
        self._parser = make_parser(key)
        self.remote = remote
        self.received: list[mavlink.MAVLink_message] = []
        self.rejected = 0
        self._transport: asyncio.DatagramTransport | None = None
        self._arrived = asyncio.Event()

    @classmethod
    async def bind(cls, host: str = "127.0.0.1", port: int = 0, **kw) -> MavPeer:
        """A peer bound to host:port (0 = free port); it answers the last address heard."""
        peer = cls(**kw)
        loop = asyncio.get_running_loop()
        await loop.create_datagram_endpoint(lambda: peer, local_addr=(host, port))
        return peer

    @classmethod
    async def connect(cls, host: str, port: int, **kw) -> MavPeer:
        """A peer that sends to host:port from a free local port."""
        return await cls.bind("127.0.0.1", 0, remote=(host, port), **kw)

    @property
    def port(self) -> int:
        """Local UDP port."""
        assert self._transport is not None
        return self._transport.get_extra_info("sockname")[1]

    def connection_made(self, transport) -> None:
        self._transport = transport

    def datagram_received(self, data: bytes, addr) -> None:
        if self.remote is None:
            self.remote = addr
        for m in self._parser.parse_buffer(data) or []:
            if isinstance(m, mavlink.MAVLink_bad_data):
                self.rejected += 1
                continue
            self.received.append(m)
        self._arrived.set()

    def send(self, msg: mavlink.MAVLink_message) -> None:
        """Encode and send to the remote (dropped until one is known)."""
        if self._transport is not None and self.remote is not None:
            self._transport.sendto(self._enc.encode(msg), self.remote)

    def heartbeat(self) -> None:
        """Send a GCS heartbeat."""
        self.send(
            mavlink.MAVLink_heartbeat_message(
                mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE, 3
            )
        )

    def command(self, target: int, command: int, *params: float, target_component: int = 1) -> None:
        """Send COMMAND_LONG with up to seven params."""
        p = [*params, *[0.0] * (7 - len(params))]
        self.send(mavlink.MAVLink_command_long_message(target, target_component, command, 0, *p))

    def ask(self, target: int, *kinds: str, hz: float = 4.0) -> None:
        """Ask `target` for messages by name at `hz` (its own time), with MAV_CMD_SET_MESSAGE_INTERVAL.

        ArduPilot (and the stub) send nothing but heartbeats to a GCS that asks for nothing.
        """
        for kind in kinds:
            msgid = getattr(mavlink, f"MAVLINK_MSG_ID_{kind}")
            self.command(target, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, msgid, 1e6 / hz)

    def of(
        self, kind: str, cond: Callable[[mavlink.MAVLink_message], bool] | None = None, since: int = 0
    ) -> list[mavlink.MAVLink_message]:
        """Received messages of a type (from index `since`) matching `cond`."""
        return [m for m in self.received[since:] if m.get_type() == kind and (cond is None or cond(m))]

    async def recv(
        self,
        kind: str,
        cond: Callable[[mavlink.MAVLink_message], bool] | None = None,
        *,
        timeout: float = 20.0,
        since: int | None = None,
    ) -> mavlink.MAVLink_message:
        """The first message of a type matching `cond` after index `since` (default: now)."""
        start = len(self.received) if since is None else since
        deadline = time.monotonic() + timeout
        while True:
            hits = self.of(kind, cond, start)
            if hits:
                return hits[0]
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError(f"no {kind} within {timeout} s")
            self._arrived.clear()
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._arrived.wait(), min(left, 0.5))

    async def booted(self, sysid: int, *, timeout: float = 20.0) -> mavlink.MAVLink_message:
        """The first heartbeat of `sysid`'s autopilot past MAV_STATE_BOOT / CALIBRATING (since the start).

        Until then ArduPilot refuses missions ("Only 0 items are supported") and arming.
        """
        booting = (mavlink.MAV_STATE_UNINIT, mavlink.MAV_STATE_BOOT, mavlink.MAV_STATE_CALIBRATING)
        return await self.recv(
            "HEARTBEAT",
            lambda m: m.get_srcSystem() == sysid and m.get_srcComponent() == 1 and m.system_status not in booting,
            since=0,
            timeout=timeout,
        )

    async def upload(
        self, target: int, items: list[mavlink.MAVLink_message], *, mission_type: int = 0, timeout: float = 20.0
    ) -> int:
        """Upload MISSION_ITEM_INT messages (answering either request kind); the ACK's result."""
        since = len(self.received)
        self.send(mavlink.MAVLink_mission_count_message(target, 1, len(items), mission_type))
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self._arrived.clear()
            for m in self.received[since:]:
                if m.get_srcSystem() != target:
                    continue
                if m.get_type() in ("MISSION_REQUEST_INT", "MISSION_REQUEST") and m.seq < len(items):
                    self.send(items[m.seq])
                elif m.get_type() == "MISSION_ACK":
                    return m.type
            since = len(self.received)
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._arrived.wait(), 0.5)
        raise TimeoutError("upload did not finish")

    def close(self) -> None:
        """Close the socket."""
        if self._transport is not None:
            self._transport.close()

    async def __aenter__(self) -> MavPeer:
        return self

    async def __aexit__(self, *exc) -> None:
        self.close()
