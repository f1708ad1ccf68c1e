"""Modes and arming as ArduPilot's vehicles check them: mode changes (AUTO's entry starts or resumes the
mission), arming and disarming, MISSION_START, the pre-arm nagging, auto-disarm on the ground and the
battery failsafe. Mixed into `SimVehicle`; each rule that differs by kind is the kind's (`kinds/`)."""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_stub.mission_protocol import MISSION

C = mavlink
Out = tuple[int, mavlink.MAVLink_message]

PREARM_PERIOD_S = 30.0  # ArduPilot repeats failing pre-arm checks every 30 s
BATTERY_WARNINGS = ((20.0, "Battery 1 is low"), (10.0, "Battery 1 is critical"))


class ModesAndArming:
    """Mode changes, arming, disarming and the automatic ones (auto-disarm, failsafe)."""

    def change_mode(self, custom_mode: int, out: list[Out]) -> None:
        """Leave the current mode for another (no checks): AUTO's exit stops the mission."""
        auto = self.modes["AUTO"]
        if self.mode == auto and custom_mode != auto and self.mstate == "running":
            self.mstate = "stopped"
        self.mode = custom_mode

    def mode_name(self, custom_mode: int | None = None) -> str:
        """The firmware's name of a mode (the current one by default)."""
        mode = self.mode if custom_mode is None else custom_mode
        return self.mode_names.get(mode, str(mode))

    def set_mode(self, custom_mode: int, out: list[Out]) -> bool:
        """A mode change asked by a GCS (SET_MODE, DO_SET_MODE): True if taken."""
        role = self.roles.get(custom_mode)
        if role is None:
            return False
        if custom_mode == self.mode:
            return True
        if self.armed and not self.ready and role in self.platform.needs_position:
            # measured: Copter "Mode change to GUIDED failed: requires position"; Rover a bare
            # "Flight mode change failed" (arming before a position is possible in both)
            out.append(self.text(C.MAV_SEVERITY_WARNING, self.platform.mode_refused(role)))
            return False
        if role == "AUTO":
            return self._enter_auto(out)
        if role == "GUIDED":
            self.guided_target = None
        self.change_mode(custom_mode, out)
        return True

    def _enter_auto(self, out: list[Out]) -> bool:
        refused = self.platform.auto_refused(self)
        if refused is not None:
            out += [self.text(sev, t) for sev, t in refused]
            return False
        self.change_mode(self.modes["AUTO"], out)
        if self.protocol.count(MISSION) <= 1:
            return True  # nothing to run
        # the mission starts (or resumes) on entering AUTO, armed or not, once there is an origin
        if self.ready:
            self._resume(out)
        else:
            self.waiting_to_start = True
        return True

    def arm(self, arm: bool, force: bool, out: list[Out]) -> int:
        """MAV_CMD_COMPONENT_ARM_DISARM (force: param2 21196); its MAV_RESULT."""
        if not arm:
            if not self.armed:
                return C.MAV_RESULT_ACCEPTED
            if not self.landed and not force:
                return C.MAV_RESULT_FAILED
            self.disarm(out)
            return C.MAV_RESULT_ACCEPTED
        if self.armed:
            return C.MAV_RESULT_ACCEPTED
        role = self.roles.get(self.mode, "")
        # "Gyros inconsistent": what 4.7 SITL says when armed too early
        why = "Gyros inconsistent" if self.booting else self.platform.arm_refused(self, role)
        if why is None and self.faults.arm_refused:
            why = self.faults.arm_refused
        if why is not None and not force:
            out.append(self.text(C.MAV_SEVERITY_CRITICAL, f"Arm: {why}"))
            return C.MAV_RESULT_FAILED
        self.armed = True
        self.ground_since = None
        out.append(self.text(C.MAV_SEVERITY_INFO, self.platform.arm_text))
        self.platform.on_armed(self, role)
        return C.MAV_RESULT_ACCEPTED

    def disarm(self, out: list[Out]) -> None:
        """Disarm now; a copter's mission starts again from its first command."""
        self.armed = False
        self.auto_armed = False
        self.ground_since = None
        out.append(self.text(C.MAV_SEVERITY_INFO, self.platform.disarm_text))
        if self.platform.rewinds_on_disarm:
            # in AUTO it starts again from the first command
            self._mission_reset()
            running = self.mode == self.modes["AUTO"] and self.mstate == "running"
            if running and not self._advance_nav(1, out):
                self._complete(out)

    def mission_start(self, first: int, out: list[Out]) -> int:
        """MAV_CMD_MISSION_START: AUTO from `first` (internal numbering); its MAV_RESULT."""
        if self.protocol.count(MISSION) <= 1:
            return C.MAV_RESULT_FAILED
        if 1 <= first < self.protocol.count(MISSION) and self.mode != self.modes["AUTO"]:
            self.set_current(first, out)
        if not self.set_mode(self.modes["AUTO"], out):
            return C.MAV_RESULT_FAILED
        self.platform.on_mission_start(self)
        if self.mstate != "running" and not self.waiting_to_start:
            self._resume(out)
        self.paused = False
        return C.MAV_RESULT_ACCEPTED

    def _auto_disarm(self, out: list[Out]) -> None:
        # Copter disarms itself after DISARM_DELAY seconds armed on the ground (measured: also
        # armed in AUTO waiting for MISSION_START, or in STABILIZE with the throttle down)
        if not self.platform.auto_disarms or not self.armed or not self.landed or self.disarm_delay <= 0:
            self.ground_since = None
            return
        climbing = self.vel[2] < -0.01
        if climbing:
            self.ground_since = None
            return
        if self.ground_since is None:
            self.ground_since = self.sim_t
        elif self.sim_t - self.ground_since >= self.disarm_delay - 1e-9:
            self.disarm(out)

    def _prearm(self, out: list[Out]) -> None:
        said = self.platform.prearm_text
        if (
            said is not None
            and not self.armed
            and not self.booting
            and not self.ready
            and self.sim_t - self.prearm_said >= PREARM_PERIOD_S
        ):
            self.prearm_said = self.sim_t
            out.append(self.text(C.MAV_SEVERITY_CRITICAL, said))

    def _battery(self, h: float, moving: bool, out: list[Out]) -> None:
        flying = self.armed and (moving or not self.landed)
        rate = (self.platform.drain if flying else 0.0) + self.faults.drain
        self.battery = max(0.0, self.battery - rate * h)
        for level, text in BATTERY_WARNINGS:
            if self.battery <= level < self.battery_warned:
                self.battery_warned = level
                out.append(self.text(C.MAV_SEVERITY_CRITICAL if level < 20 else C.MAV_SEVERITY_WARNING, text))
                if level < 20 and self.armed:
                    # ArduPilot's default battery failsafe: land a copter, hold a rover.
                    self.change_mode(self.modes[self.platform.failsafe_mode], out)
