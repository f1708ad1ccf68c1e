"""Modes and arming as ArduPilot's vehicles check them: mode changes (AUTO's entry starts or resumes the
mission), arming and disarming, MISSION_START, landing's touchdown, the pre-arm nagging and auto-disarm on
the ground. Each rule that differs by kind is the kind's (`kinds/`); the mission is the executor's."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_stub.body import Body
from sitl_stub.clock import BootClock
from sitl_stub.executor import MissionExecutor
from sitl_stub.faults import FaultState
from sitl_stub.kinematics import Position
from sitl_stub.mission_protocol import MISSION
from sitl_stub.voice import Voice
from sitl_stub.wire import Out

if TYPE_CHECKING:
    from sitl_stub.kinds.base import Kind

C = mavlink

PREARM_PERIOD_S = 30.0  # ArduPilot repeats failing pre-arm checks every 30 s


class Modes:
    """The flight mode, whether armed, and what arming and the modes decide (GUIDED's target included)."""

    def __init__(
        self,
        *,
        kind: Kind,
        modes: Mapping[str, int],
        names: Mapping[int, str],
        boot_mode: int,
        mission: MissionExecutor,
        body: Body,
        clock: BootClock,
        voice: Voice,
        faults: FaultState,
        auto_options: int,
    ) -> None:
        self.kind = kind
        self.modes = modes  # custom_mode by the names the kind's rules use
        self.names = names  # the firmware's own name of each custom_mode
        self.roles = {n: r for r, n in reversed(list(modes.items()))}  # custom_mode -> the rules' name
        self.boot_mode = boot_mode
        self.mission, self.body, self.clock, self.voice, self.faults = mission, body, clock, voice, faults
        self.auto_options = auto_options  # copter AUTO_OPTIONS
        self.disarm_delay = 10.0  # copter DISARM_DELAY, seconds armed on the ground before disarming
        self.reset()

    def reset(self) -> None:
        """As at boot: disarmed in the firmware's first mode."""
        self.mode = self.boot_mode
        self.armed = False
        self.auto_armed = False  # Copter's auto_armed: the mission may move it (the throttle was raised)
        self.guided_target: Position | None = None
        self.ground_since: float | None = None
        self.prearm_said = self.clock.sim_t

    @property
    def in_auto(self) -> bool:
        return self.mode == self.modes["AUTO"]

    def role(self, custom_mode: int | None = None) -> str:
        """The rules' name of a mode (the current one by default), "" for one they do not name."""
        return self.roles.get(self.mode if custom_mode is None else custom_mode, "")

    def name(self, custom_mode: int | None = None) -> str:
        """The firmware's name of a mode (the current one by default)."""
        mode = self.mode if custom_mode is None else custom_mode
        return self.names.get(mode, str(mode))

    def change(self, custom_mode: int) -> None:
        """Leave the current mode for another (no checks): AUTO's exit stops the mission."""
        if self.in_auto and custom_mode != self.modes["AUTO"]:
            self.mission.stop()
        self.mode = custom_mode

    def set_mode(self, custom_mode: int, out: list[Out]) -> bool:
        """A mode change asked by a GCS (SET_MODE, DO_SET_MODE): True if taken."""
        role = self.roles.get(custom_mode)
        if role is None:
            return False
        if custom_mode == self.mode:
            return True
        if self.armed and not self.clock.ready and role in self.kind.needs_position:
            # measured: Copter "Mode change to GUIDED failed: requires position"; Rover a bare
            # "Flight mode change failed" (arming before a position is possible in both)
            out.append(self.voice.text(C.MAV_SEVERITY_WARNING, self.kind.mode_refused(role)))
            return False
        if role == "AUTO":
            return self._enter_auto(out)
        if role == "GUIDED":
            self.guided_target = None
        self.change(custom_mode)
        return True

    def _enter_auto(self, out: list[Out]) -> bool:
        refused = self.kind.auto_refused(
            armed=self.armed,
            landed=self.body.landed,
            has_mission=self.mission.store.count(MISSION) > 1,
            starts_with_takeoff=self.mission.starts_with_takeoff(),
        )
        if refused is not None:
            out += [self.voice.text(sev, t) for sev, t in refused]
            return False
        self.change(self.modes["AUTO"])
        if self.mission.store.count(MISSION) <= 1:
            return True  # nothing to run
        # the mission starts (or resumes) on entering AUTO, armed or not, once there is an origin
        if self.clock.ready:
            self.mission.resume(out)
        else:
            self.mission.waiting_to_start = True
        return True

    def arm(self, arm: bool, force: bool, out: list[Out]) -> int:
        """MAV_CMD_COMPONENT_ARM_DISARM (force: param2 21196); its MAV_RESULT."""
        if not arm:
            if not self.armed:
                return C.MAV_RESULT_ACCEPTED
            if not self.body.landed and not force:
                return C.MAV_RESULT_FAILED
            self.disarm(out)
            return C.MAV_RESULT_ACCEPTED
        if self.armed:
            return C.MAV_RESULT_ACCEPTED
        role = self.role()
        # "Gyros inconsistent": what 4.7 SITL says when armed too early
        why = (
            "Gyros inconsistent"
            if self.clock.booting
            else self.kind.arm_refused(
                role,
                ready=self.clock.ready,
                has_mission=self.mission.store.count(MISSION) > 1,
                auto_options=self.auto_options,
            )
        )
        if why is None and self.faults.arm_refused:
            why = self.faults.arm_refused
        if why is not None and not force:
            out.append(self.voice.text(C.MAV_SEVERITY_CRITICAL, f"Arm: {why}"))
            return C.MAV_RESULT_FAILED
        self.armed = True
        self.ground_since = None
        out.append(self.voice.text(C.MAV_SEVERITY_INFO, self.kind.arm_text))
        if self.kind.auto_armed_on_arming(role, self.auto_options):
            self.auto_armed = True  # take off without raising the throttle
        return C.MAV_RESULT_ACCEPTED

    def disarm(self, out: list[Out]) -> None:
        """Disarm now; a copter's mission starts again from its first command."""
        self.armed = False
        self.auto_armed = False
        self.ground_since = None
        out.append(self.voice.text(C.MAV_SEVERITY_INFO, self.kind.disarm_text))
        if self.kind.rewinds_on_disarm:
            # in AUTO it starts again from the first command
            mission = self.mission
            mission.reset()
            if self.in_auto and mission.running and not mission.advance_nav(1, out):
                mission.complete_run(out)

    def land(self, h: float, out: list[Out]) -> bool:
        """One step of descent; disarms on touching down, as ArduPilot does. True while descending."""
        moved = self.body.descend(h)
        if self.body.landed and self.armed:
            self.body.pos = replace(self.body.pos, alt=0.0)
            self.disarm(out)
        return moved

    def mission_start(self, first: int, out: list[Out]) -> int:
        """MAV_CMD_MISSION_START: AUTO from `first` (internal numbering); its MAV_RESULT."""
        mission = self.mission
        if mission.store.count(MISSION) <= 1:
            return C.MAV_RESULT_FAILED
        if 1 <= first < mission.store.count(MISSION) and not self.in_auto:
            mission.set_current(first, out)
        if not self.set_mode(self.modes["AUTO"], out):
            return C.MAV_RESULT_FAILED
        if self.kind.start_arms_auto:
            self.auto_armed = True  # it takes off without the pilot's throttle
        if not mission.running and not mission.waiting_to_start:
            mission.resume(out)
        mission.paused = False
        return C.MAV_RESULT_ACCEPTED

    def auto_disarm(self, out: list[Out]) -> None:
        """Copter disarms itself after DISARM_DELAY seconds armed on the ground (measured: also armed in
        AUTO waiting for MISSION_START, or in STABILIZE with the throttle down)."""
        if not self.kind.auto_disarms or not self.armed or not self.body.landed or self.disarm_delay <= 0:
            self.ground_since = None
            return
        climbing = self.body.vel[2] < -0.01
        if climbing:
            self.ground_since = None
            return
        if self.ground_since is None:
            self.ground_since = self.clock.sim_t
        elif self.clock.sim_t - self.ground_since >= self.disarm_delay - 1e-9:
            self.disarm(out)

    def prearm(self, out: list[Out]) -> None:
        """The pre-arm failure repeated while it waits for a position."""
        said = self.kind.prearm_text
        clock = self.clock
        if (
            said is not None
            and not self.armed
            and not clock.booting
            and not clock.ready
            and clock.sim_t - self.prearm_said >= PREARM_PERIOD_S
        ):
            self.prearm_said = clock.sim_t
            out.append(self.voice.text(C.MAV_SEVERITY_CRITICAL, said))
