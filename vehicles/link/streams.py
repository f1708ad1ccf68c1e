"""What keeps a link's vehicles talking: the GCS heartbeat, and the telemetry streams asked for again when a
vehicle falls quiet (a reboot, or requests lost on the way)."""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from vehicles.link.registry import Registry, VehicleState

STREAMS_STALE = 3.0  # seconds without a position before the telemetry streams are asked for again


class Streams:
    """The GCS heartbeat every `interval` seconds and each vehicle's telemetry requests (`link.streams`).

    Its ports: `send` (a message, to one sysid or None for every vehicle), the `clock`, the `registry` it
    reads the vehicles' positions and firmware from."""

    def __init__(
        self,
        *,
        send: Callable[[Any, int | None], None],
        clock: Callable[[], float],
        registry: Registry,
        interval: float | None,
    ) -> None:
        self._send, self._clock, self._registry = send, clock, registry
        self.interval = interval  # None or 0: no heartbeat (tests that drive the link by hand)
        self._asked: dict[int, float] = {}  # sysid -> when its streams were last asked for

    async def heartbeats(self) -> None:
        """Send our heartbeat forever, asking quiet vehicles for their streams again."""
        assert self.interval  # the link starts this task only with an interval
        msg = mavlink.MAVLink_heartbeat_message(
            mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE, 3
        )
        while True:
            self._send(msg, None)
            now = self._clock()
            for state in self._registry.vehicles():
                # a rebooted vehicle, or requests lost on the way, leave the monitor blind: ask again
                quiet = state.position is None or now - state.position.time > STREAMS_STALE
                if quiet and now - self._asked.get(state.sysid, -1e9) > STREAMS_STALE:
                    self.ask(state, now)
            await asyncio.sleep(self.interval)

    def ask(self, state: VehicleState, now: float) -> None:
        """Ask a vehicle for the telemetry the monitor reads (MAV_CMD_SET_MESSAGE_INTERVAL, no wait for acks)."""
        self._asked[state.sysid] = now
        for msgid, hz in state.firmware.streams.items():
            self._send(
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
