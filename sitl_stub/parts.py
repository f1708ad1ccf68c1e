"""The parts one stub vehicle is made of, as the firmware's encoders and the command handlers reach them.

Each part owns its state (the clock its time, the body its position, the executor its run, the modes the
mode and arming); `Parts` only holds them together, as MAVSDK's `System` holds one plugin per concern.
`message` encodes a telemetry message by id (the vehicle gives it: the firmware fills some of them).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_stub.battery import Battery
from sitl_stub.body import Body
from sitl_stub.clock import BootClock
from sitl_stub.executor import MissionExecutor
from sitl_stub.faults import FaultState
from sitl_stub.mission_protocol import MissionServer
from sitl_stub.modes import Modes
from sitl_stub.payloads import Payloads
from sitl_stub.streams import Streams
from sitl_stub.voice import Voice

if TYPE_CHECKING:
    from sitl_stub.kinds.base import Kind

C = mavlink


@dataclass(kw_only=True, eq=False)
class Parts:
    """One vehicle's parts."""

    sysid: int
    kind: Kind
    clock: BootClock
    body: Body
    voice: Voice
    faults: FaultState
    battery: Battery
    store: MissionServer
    mission: MissionExecutor
    modes: Modes
    payloads: Payloads
    streams: Streams
    relays: dict[int, bool]
    message: Callable[[int], mavlink.MAVLink_message | None]

    def system_status(self) -> int:
        """Heartbeat system_status (CRITICAL on an empty battery), as the kind fills it."""
        if self.clock.booting:
            return self.kind.booting_status
        if self.battery.level <= 10.0:
            return C.MAV_STATE_CRITICAL
        return self.kind.system_status(armed=self.modes.armed, ready=self.clock.ready, mode=self.modes.role())
