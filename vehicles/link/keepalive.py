"""What keeps a link's vehicles talking: the GCS heartbeat, and the telemetry streams asked for again when a
vehicle falls quiet (a reboot, or requests lost on the way). A mixin of `Link`."""

from __future__ import annotations

import asyncio

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from vehicles.link.registry import VehicleState

STREAMS_STALE = 3.0  # seconds without a position before the telemetry streams are asked for again


class KeepAlive:
    """The GCS heartbeat and stream requests of a `Link` (which provides `send`, `registry`, `now`)."""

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
