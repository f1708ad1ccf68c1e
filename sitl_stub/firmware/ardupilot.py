"""ArduPilot 4.7 (ArduCopter, ArduRover) on the wire, as measured on SITL: the stub's default firmware."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_stub.mission_protocol import MISSION, MissionRules
from sitl_stub.streams import ALL_GROUPS
from sitl_stub.wire import clamp_int, finite

if TYPE_CHECKING:
    from sitl_stub.firmware.base import Handler
    from sitl_stub.kinds.base import Kind
    from sitl_stub.parts import Parts

C = mavlink


@dataclass(frozen=True)
class ArduPilot:
    """ArduPilot: home is mission item 0, a mode is one custom_mode number per vehicle type."""

    name: str = "ardupilot"
    autopilot: int = C.MAV_AUTOPILOT_ARDUPILOTMEGA
    mission: MissionRules = field(default_factory=MissionRules)
    narrates: bool = True
    auto_options: int = 0  # copter AUTO_OPTIONS at boot

    def modes(self, kind: Kind) -> Mapping[str, int]:
        return kind.modes

    def mode_names(self, kind: Kind) -> Mapping[int, str]:
        return {v: k for k, v in kind.modes.items()}

    def boot_mode(self, kind: Kind) -> int:
        return 0  # STABILIZE, MANUAL

    def boot_streams(self, kind: Kind) -> tuple[str, ...]:
        return ALL_GROUPS if kind.boot_streams else ()

    def commands(self) -> Mapping[int, Handler]:
        return {}

    def heartbeat(self, v: Parts) -> mavlink.MAVLink_message:
        # only custom_mode really matters; GUIDED_ENABLED while the position controller flies, never
        # AUTO_ENABLED, manual input always
        m = v.modes
        base = C.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | C.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED | v.kind.heartbeat_flags()
        if m.armed:
            base |= C.MAV_MODE_FLAG_SAFETY_ARMED
        if m.role() in ("AUTO", "GUIDED", "RTL"):
            base |= C.MAV_MODE_FLAG_GUIDED_ENABLED
        booting_mode = v.kind.booting_mode
        mode = booting_mode if booting_mode is not None and v.clock.booting else m.mode
        return mavlink.MAVLink_heartbeat_message(v.kind.mav_type, self.autopilot, base, mode, v.system_status(), 3)

    def mission_current(self, v: Parts, echo: int | None = None) -> mavlink.MAVLink_message:
        # MISSION_SET_CURRENT is answered with the seq asked for, even a DO item's that AP_Mission never holds
        # (GCS_MAVLINK::handle_mission_set_current: GCSs take that echo as the ACK); else the nav command's
        seq = v.mission.current_seq if echo is None else echo
        total = max(0, len(v.mission.mission_items()) - 1)  # its total excludes home
        mission_mode = 1 if v.modes.in_auto else 0
        return mavlink.MAVLink_mission_current_message(seq, total, self.mission_state(v), mission_mode)

    def picture_report(self, v: Parts, index: int) -> mavlink.MAVLink_message:
        # AP_Camera_Backend::send_camera_feedback: camera 0, image_index, where the AHRS is (MSL and relative
        # altitudes in m), attitude (yaw: the heading), flags PHOTO; time in µs (of the boot: no GPS epoch)
        pos = v.body.pos
        return mavlink.MAVLink_camera_feedback_message(
            round((v.clock.sim_t - v.clock.boot_t) * 1e6),
            0,
            0,
            index,
            clamp_int(pos.lat * 1e7),
            clamp_int(pos.lon * 1e7),
            pos.alt + v.body.home_amsl,
            pos.alt,
            0.0,
            0.0,
            finite(v.body.heading),
            0.0,
            C.CAMERA_FEEDBACK_PHOTO,
            0,
        )

    def current_index(self, v: Parts) -> int | None:
        return v.mission.nav_idx  # AP_Mission's current nav command, whatever a set-current asked for

    def mission_state(self, v: Parts) -> int:
        # GCS_MAVLINK::mission_state: AP_Mission's own state (stopped reads NOT_STARTED, wherever it stopped);
        # PAUSED only from ArduCopter's override, while mode_auto is paused
        if v.store.count(MISSION) <= 1:
            return C.MISSION_STATE_NO_MISSION
        if v.mission.complete:
            return C.MISSION_STATE_COMPLETE
        if v.mission.running:
            return C.MISSION_STATE_PAUSED if v.mission.paused else C.MISSION_STATE_ACTIVE
        return C.MISSION_STATE_NOT_STARTED


ARDUPILOT = ArduPilot()
