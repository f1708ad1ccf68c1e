"""What a vehicle kind is to the GCS: its MAVLink type, modes, the commands it executes, its service actions."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

from pymavlink.dialects.v20 import ardupilotmega as mavlink

Params = tuple[float | None, ...]  # param1..param7; 5-7 are x, y, z of a command without a position


@dataclass(frozen=True, kw_only=True)
class ServiceAction:
    """The mission items a service needs: a command with its params at the task's start (and end)."""

    command: int
    params: Params = (None, None, None, None)
    end_params: Params | None = None  # e.g. relay off


@dataclass(frozen=True, kw_only=True)
class ArduKind:
    """An ArduPilot vehicle kind (copter, rover) and the table of what it executes.

    Mode names and numbers live with the link (`vehicles.link.registry.MODES`), which reads them off heartbeats.
    """

    name: str
    mav_type: int
    executes: frozenset[int]
    flies: bool
    cruise_altitude: float
    services: dict[str, ServiceAction] = field(default_factory=dict)

    def can_execute(self, command: int) -> bool:
        return command in self.executes


class VehicleKind(Protocol):
    name: str
    mav_type: int
    flies: bool

    def can_execute(self, command: int) -> bool: ...


C = mavlink
# MAV_CMD_DO_DIGICAM_CONTROL: param5 = 1 takes a picture (ArduPilot keeps it in x as shooting_cmd)
CAMERA = ServiceAction(command=C.MAV_CMD_DO_DIGICAM_CONTROL, params=(0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0))


# MAV_CMD_DO_SET_RELAY: param1 relay instance, param2 setting (1 on, 0 off)
def relay(instance: int) -> ServiceAction:
    return ServiceAction(
        command=C.MAV_CMD_DO_SET_RELAY,
        params=(float(instance), 1.0, None, None),
        end_params=(float(instance), 0.0, None, None),
    )


COMMON_COMMANDS = frozenset(
    {
        C.MAV_CMD_NAV_WAYPOINT,
        C.MAV_CMD_NAV_LOITER_UNLIM,
        C.MAV_CMD_NAV_LOITER_TIME,
        C.MAV_CMD_NAV_RETURN_TO_LAUNCH,
        C.MAV_CMD_NAV_DELAY,
        C.MAV_CMD_CONDITION_DELAY,
        C.MAV_CMD_DO_CHANGE_SPEED,
        C.MAV_CMD_DO_JUMP,
        C.MAV_CMD_DO_DIGICAM_CONTROL,
        C.MAV_CMD_DO_SET_CAM_TRIGG_DIST,  # survey lanes: a photo every N metres (ArduPilot and PX4)
        C.MAV_CMD_IMAGE_START_CAPTURE,
        C.MAV_CMD_DO_SET_RELAY,
        C.MAV_CMD_DO_SET_SERVO,
        C.MAV_CMD_DO_SET_ACTUATOR,  # PX4's servo and relay (ArduPilot refuses it: UNSUPPORTED)
    }
)

DEFAULT_SERVICES = {
    "cam_ir": CAMERA,
    "cam_eo": CAMERA,
    "camera": CAMERA,
    "marker": relay(0),
    "theodolite": relay(1),
}
