"""Which telemetry a vehicle streams and when each message is next due, in its simulated time.

Unasked, a vehicle sends only its heartbeat (and its payloads'); the rest streams once asked with
MAV_CMD_SET_MESSAGE_INTERVAL or REQUEST_DATA_STREAM (groups measured on 4.7 SITL). A reboot forgets them.
"""

from __future__ import annotations

from collections.abc import Callable

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_stub.clock import BootClock
from sitl_stub.wire import Out

C = mavlink

MIN_WALL_PERIOD_S = 0.05  # stream rates scale with speedup up to 20 Hz wall per stream

STREAM_IDS = {
    "HEARTBEAT": C.MAVLINK_MSG_ID_HEARTBEAT,
    "SYS_STATUS": C.MAVLINK_MSG_ID_SYS_STATUS,
    "GLOBAL_POSITION_INT": C.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
    "MISSION_CURRENT": C.MAVLINK_MSG_ID_MISSION_CURRENT,
    "EXTENDED_SYS_STATE": C.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
    "HOME_POSITION": C.MAVLINK_MSG_ID_HOME_POSITION,
    "GPS_RAW_INT": C.MAVLINK_MSG_ID_GPS_RAW_INT,
}
STREAMABLE = {v: k for k, v in STREAM_IDS.items() if k != "HEARTBEAT"}
# SET_MESSAGE_INTERVAL 0 asks for the default rate
DEFAULT_PERIODS = {
    "SYS_STATUS": 1.0,
    "GLOBAL_POSITION_INT": 0.25,
    "MISSION_CURRENT": 1.0,
    "EXTENDED_SYS_STATE": 1.0,
    "HOME_POSITION": 5.0,
    "GPS_RAW_INT": 1.0,
}
# REQUEST_DATA_STREAM groups, of the messages the stub has (measured on 4.7 SITL)
DATA_STREAMS = {
    C.MAV_DATA_STREAM_EXTENDED_STATUS: ("SYS_STATUS", "MISSION_CURRENT", "GPS_RAW_INT"),
    C.MAV_DATA_STREAM_POSITION: ("GLOBAL_POSITION_INT",),
}
ALL_GROUPS = tuple(n for group in DATA_STREAMS.values() for n in group)


class Streams:
    """Stream periods and due times; `build` encodes a message by id, `payload_beats` the payloads' heartbeats."""

    def __init__(
        self,
        clock: BootClock,
        unasked: tuple[str, ...],
        *,
        build: Callable[[int], mavlink.MAVLink_message | None],
        payload_beats: Callable[[], list[Out]],
    ) -> None:
        self.clock = clock
        self.build = build
        self.payload_beats = payload_beats
        self.reset(unasked)

    def reset(self, unasked: tuple[str, ...]) -> None:
        """As at boot: the heartbeat and what the firmware streams unasked."""
        self.periods: dict[str, float] = {"HEARTBEAT": 1.0} | {name: 1.0 for name in unasked}
        self._due: dict[str, float] = {}
        self._boot_t = self.clock.sim_t
        self._payload_due = self.clock.sim_t

    def request_data_stream(self, stream_id: int, rate_hz: int, start_stop: int) -> None:
        """REQUEST_DATA_STREAM: start or stop a group at `rate_hz`."""
        names = DATA_STREAMS.get(stream_id, ()) if stream_id != C.MAV_DATA_STREAM_ALL else ALL_GROUPS
        for name in names:
            if start_stop == 0 or rate_hz <= 0:
                self.periods.pop(name, None)
            else:
                self.periods[name] = 1.0 / rate_hz

    def set_interval(self, msg_id: int, interval_us: float) -> bool:
        """MAV_CMD_SET_MESSAGE_INTERVAL: -1 stops, 0 is the default rate; False for a message it has not."""
        name = STREAMABLE.get(msg_id)
        if name is None:
            return False
        if interval_us < 0:
            self.periods.pop(name, None)
        elif interval_us == 0:
            self.periods[name] = DEFAULT_PERIODS[name]
        else:
            self.periods[name] = interval_us / 1e6  # in the vehicle's own (simulated) time
        return True

    def due(self, out: list[Out]) -> None:
        """Append what is due now: while booting only heartbeats; payload heartbeats at 1 Hz."""
        clock = self.clock
        floor = MIN_WALL_PERIOD_S * clock.speedup
        booting = clock.booting
        for name, period in self.periods.items():
            if booting and name != "HEARTBEAT":
                continue
            due = self._due.get(name, self._boot_t)
            if clock.sim_t + 1e-9 >= due:
                out.append((1, self.build(STREAM_IDS[name])))
                self._due[name] = max(due + max(period, floor), clock.sim_t)
        if clock.sim_t + 1e-9 >= self._payload_due:
            self._payload_due = max(self._payload_due + max(1.0, floor), clock.sim_t)
            out += self.payload_beats()
