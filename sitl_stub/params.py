"""A small ArduPilot-named parameter table, so GCSs that read or set parameters get answers.

Only parameters the simulation uses are writable; the rest are read-only facts. Values are
sent as PARAM_VALUE with ArduPilot's types; a PARAM_SET of an unknown name is ignored (no
reply), as on ArduPilot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

REAL32 = mavlink.MAV_PARAM_TYPE_REAL32
INT16 = mavlink.MAV_PARAM_TYPE_INT16
INT8 = mavlink.MAV_PARAM_TYPE_INT8
INT32 = mavlink.MAV_PARAM_TYPE_INT32


@dataclass(frozen=True, kw_only=True)
class Param:
    """One parameter: its MAVLink type, and whether a PARAM_SET may change it."""

    name: str
    type: int
    writable: bool = False


# MAV_SYSID is 4.7's name (SYSID_THISMAV before)
COPTER = (
    Param(name="MAV_SYSID", type=INT16),
    Param(name="FRAME_CLASS", type=INT8),
    Param(name="WPNAV_SPEED", type=REAL32, writable=True),
    Param(name="WPNAV_SPEED_UP", type=REAL32),
    Param(name="WPNAV_SPEED_DN", type=REAL32),
    Param(name="WPNAV_RADIUS", type=REAL32),
    Param(name="RTL_ALT", type=INT16),
    Param(name="BATT_CAPACITY", type=INT16),
    Param(name="MIS_TOTAL", type=INT16),
    Param(name="AUTO_OPTIONS", type=INT32, writable=True),
    Param(name="DISARM_DELAY", type=INT8, writable=True),
    Param(name="FENCE_TOTAL", type=INT8),
    Param(name="RALLY_TOTAL", type=INT8),
)
ROVER = (
    Param(name="MAV_SYSID", type=INT16),
    Param(name="FRAME_CLASS", type=INT8),
    Param(name="WP_SPEED", type=REAL32, writable=True),
    Param(name="WP_RADIUS", type=REAL32),
    Param(name="BATT_CAPACITY", type=INT16),
    Param(name="MIS_TOTAL", type=INT16),
    Param(name="FENCE_TOTAL", type=INT8),
    Param(name="RALLY_TOTAL", type=INT8),
)


class ParamTable:
    """Parameter values read from (and written to) a vehicle through two callables."""

    def __init__(self, params: tuple[Param, ...], read, write) -> None:
        self.params = params
        self._index = {p.name: i for i, p in enumerate(self.params)}
        self._read, self._write = read, write

    def value(self, index: int) -> mavlink.MAVLink_message:
        """PARAM_VALUE of the parameter at `index`."""
        p = self.params[index]
        return mavlink.MAVLink_param_value_message(
            p.name.encode(), float(self._read(p.name)), p.type, len(self.params), index
        )

    def handle(self, msg: mavlink.MAVLink_message) -> list[mavlink.MAVLink_message]:
        """Answer PARAM_REQUEST_LIST, PARAM_REQUEST_READ and PARAM_SET."""
        kind = msg.get_type()
        if kind == "PARAM_REQUEST_LIST":
            return [self.value(i) for i in range(len(self.params))]
        if kind == "PARAM_REQUEST_READ":
            i = msg.param_index if msg.param_index >= 0 else self._index.get(msg.param_id, -1)
            return [self.value(i)] if 0 <= i < len(self.params) else []
        if kind == "PARAM_SET":
            i = self._index.get(msg.param_id)
            if i is None:
                return []
            p = self.params[i]
            if p.writable and math.isfinite(msg.param_value):
                self._write(p.name, msg.param_value)
            return [self.value(i)]  # the value in force, changed or not
        return []


def fence_total(items: int) -> int:
    """FENCE_TOTAL as AC_PolyFence_loader sets it for the old fence protocol: 0 for none, 5 under 3 points,
    else their number + 2 (a circle counts: 4 vertices and a circle read 7 on ArduCopter 4.7 SITL)."""
    return 0 if items == 0 else 5 if items < 3 else items + 2
