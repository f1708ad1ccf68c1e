"""mode_auto's side of a mission, as ArduPilot's vehicles run it: starting and verifying each command
AP_Mission hands over (take-off, waypoints and their holds, delays, landing, RTL; speed, relays, camera),
flying the loaded nav command, and the vehicle's exit_mission at the end. It owns the nav command's
phase, timers and target; what it moves comes through its ports (body, relays, payloads, voice, the land
and disarm calls of the modes)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_stub import storage
from sitl_stub.body import MAX_SPEED, Body
from sitl_stub.clock import BootClock
from sitl_stub.faults import FaultState
from sitl_stub.item import Item
from sitl_stub.kinematics import Position, horizontal_distance
from sitl_stub.payloads import Payloads
from sitl_stub.voice import Voice
from sitl_stub.wire import Out

if TYPE_CHECKING:
    from sitl_stub.kinds.base import Kind

C = mavlink


class AutoCommands:
    """Starts, verifies and flies mission commands for one vehicle of one kind."""

    def __init__(
        self,
        *,
        kind: Kind,
        body: Body,
        clock: BootClock,
        voice: Voice,
        faults: FaultState,
        payloads: Payloads,
        relays: dict[int, bool],
        armed: Callable[[], bool],
        land: Callable[[float, list[Out]], bool],
        disarm: Callable[[list[Out]], None],
    ) -> None:
        self.kind, self.body, self.clock, self.voice, self.faults = kind, body, clock, voice, faults
        self.payloads, self.relays = payloads, relays
        self.armed, self.land, self.disarm = armed, land, disarm
        self.blocked_said: set[int] = set()  # blocked ways it has reported (once each)
        self.reset()

    def reset(self) -> None:
        """No command loaded."""
        self._nav_start()
        self.do_timer: float | None = None

    def _nav_start(self) -> None:
        self.nav_phase = "go"
        self.nav_timer: float | None = None
        self.nav_said = False
        self.nav_target: Position | None = None

    def _target(self) -> Position:
        """The running nav command's target: start_nav sets it for every command that moves."""
        assert self.nav_target is not None, "a nav command that moves has a target from its start"
        return self.nav_target

    def _since(self, timer: float | None) -> float:
        """Seconds since a command's timer: set when its wait starts, before it is verified."""
        assert timer is not None, "a command's wait is verified only once it started"
        return self.clock.sim_t - timer

    def _say_start(self, i: int, it: Item, out: list[Out]) -> None:
        name = storage.mission_text(it.command)
        if name is not None:
            self.voice.narrate(out, C.MAV_SEVERITY_INFO, f"Mission: {i} {name}")

    def start_nav(self, i: int, it: Item, out: list[Out]) -> bool:
        """Start nav command `i`; False if this kind's mode_auto cannot run it (the mission moves on)."""
        self._say_start(i, it, out)
        self._nav_start()
        if it.command not in self.kind.nav_supported:
            return False  # mode_auto cannot run it: the mission moves on (rover: takeoff, land)
        cmd = it.command
        if cmd == C.MAV_CMD_NAV_TAKEOFF:
            alt = self.body.target_of(it).alt
            self.nav_target = replace(
                self.body.pos, alt=max(alt, self.body.pos.alt + (1.0 if self.body.landed else 0.0))
            )
        elif cmd == C.MAV_CMD_NAV_DELAY:
            seconds = it.param1 if it.param1 > 0 else 0.0  # an absolute UTC time is not simulated
            self.nav_timer = self.clock.sim_t
            self.voice.narrate(out, C.MAV_SEVERITY_INFO, f"Delaying {int(seconds)} sec")
        elif cmd == C.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            self.nav_phase = "rtl"
        elif cmd == C.MAV_CMD_NAV_LAND and it.x == 0 and it.y == 0:
            self.nav_phase = "descend"
        else:
            self.nav_target = self.body.target_of(it)
        return True

    def verify_nav(self, seq: int, it: Item, out: list[Out]) -> bool:
        """Whether nav command `seq` is done (then it is reported reached)."""
        cmd = it.command
        done = False
        if cmd == C.MAV_CMD_NAV_TAKEOFF:
            done = self.body.pos.alt >= self._target().alt - 0.01
        elif cmd == C.MAV_CMD_NAV_DELAY:
            done = self._since(self.nav_timer) > max(0.0, it.param1) - 1e-9
        elif cmd in (C.MAV_CMD_NAV_LAND, C.MAV_CMD_NAV_LOITER_UNLIM):
            return False  # a copter's landing ends in disarming; an unlimited loiter never ends
        elif cmd == C.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            if self.kind.flies:
                return False  # lands and disarms, like a landing
            done = horizontal_distance(self.body.pos, self.body.home) <= 0.01
        elif self.nav_phase == "hold":
            if cmd == C.MAV_CMD_NAV_LOITER_TURNS:
                radius = max(abs(it.param3), 1.0)
                hold = max(0.0, it.param1) * 2 * math.pi * radius / max(self.body.speed, 0.1)
            else:
                hold = self.kind.hold_seconds(it.param1)
            done = self._since(self.nav_timer) >= hold - 1e-9
            if done:
                for sev, t in self.kind.done_texts(cmd, seq):
                    self.voice.narrate(out, sev, t)
        return done

    def start_do(self, i: int, it: Item, out: list[Out]) -> None:
        """Start DO (or condition) command `i`: its effect, if the stub simulates one."""
        self._say_start(i, it, out)
        self.do_timer = self.clock.sim_t
        cmd = it.command
        if cmd == C.MAV_CMD_DO_CHANGE_SPEED:
            if it.param2 > 0:
                self.body.speed = min(it.param2, MAX_SPEED)
                said = self.kind.speed_text(it.param2)
                if said is not None:
                    self.voice.narrate(out, C.MAV_SEVERITY_INFO, said)
        elif cmd == C.MAV_CMD_DO_SET_RELAY:
            n, v = int(it.param1), it.param2
            self.relays[n] = (not self.relays.get(n, False)) if v == 2 else bool(v)
        elif cmd == C.MAV_CMD_DO_DIGICAM_CONTROL:
            if it.x == 1:  # shooting_cmd: AP_Camera takes a picture only for 1
                out += self.payloads.capture(None)
        elif cmd == C.MAV_CMD_DO_SET_CAM_TRIGG_DIST:
            self.payloads.set_trigger_distance(it.param1)  # AP_Mission's start_command_camera
            if it.param3 == 1:
                out += self.payloads.capture(None)  # and one picture at once
        elif cmd == C.MAV_CMD_IMAGE_START_CAPTURE:
            out += self.payloads.capture(None)  # one picture per command (an interval series is not simulated)
        # Other DO commands are accepted and have no simulated effect.

    def verify_do(self, it: Item, out: list[Out]) -> bool:
        """Whether a DO or condition command is done (then it is reported reached)."""
        cmd = it.command
        if cmd == C.MAV_CMD_CONDITION_DELAY:
            done = self._since(self.do_timer) > max(0.0, it.param1) - 1e-9
        elif cmd == C.MAV_CMD_CONDITION_DISTANCE:
            target = self.nav_target
            done = target is None or horizontal_distance(self.body.pos, target) < it.param1
        elif cmd == C.MAV_CMD_CONDITION_YAW:
            done = self._since(self.do_timer) >= 1.0  # the turn itself is not simulated
        elif cmd in self.kind.do_known:
            done = True
        else:
            self.voice.narrate(out, C.MAV_SEVERITY_WARNING, f"Skipping invalid cmd #{cmd}")
            done = True
        return done

    def fly(self, seq: int, it: Item, h: float, out: list[Out]) -> bool:
        """Fly or drive towards what nav command `seq` asks; True while moving."""
        cmd = it.command
        if self.nav_phase == "rtl":
            return self.kind.rtl(self.body, h, out, self.land)
        if cmd == C.MAV_CMD_NAV_DELAY:
            return False
        if cmd == C.MAV_CMD_NAV_TAKEOFF:
            return not self.body.goto(self._target(), h)
        if cmd == C.MAV_CMD_NAV_LAND:
            if self.nav_phase == "go":
                if self.body.goto(replace(self._target(), alt=self.body.pos.alt), h):
                    self.nav_phase = "descend"
                return True
            return self.land(h, out)
        if self.nav_phase != "go":
            return False
        target = self._target()
        short = self.faults.blocked.get(seq, 0.0)
        arrived = self.body.goto(target, h, short)
        if short:
            remaining = horizontal_distance(self.body.pos, target)
            if remaining <= short + 0.01 and seq not in self.blocked_said:
                self.blocked_said.add(seq)
                out.append(
                    self.voice.text(C.MAV_SEVERITY_WARNING, f"Way blocked: stopped {remaining:.0f}m short of #{seq}")
                )
        elif arrived:
            self.nav_phase = "hold"
            self.nav_timer = self.clock.sim_t
            said = self.kind.arrived_text(it, seq)
            if said is not None:
                self.voice.narrate(out, C.MAV_SEVERITY_INFO, said)
            return False
        return True

    def exit_mission(self, out: list[Out]) -> None:
        """The vehicle's exit_mission, once AP_Mission has run its last command."""
        if self.kind.disarms_at_end and self.armed() and self.body.landed:
            self.disarm(out)  # landed at the end: safe to disarm (no text otherwise; it hovers)
        if self.kind.end_text is not None:
            self.voice.narrate(out, C.MAV_SEVERITY_NOTICE, self.kind.end_text)  # and stays in AUTO, stopped

    def list_changed(self) -> None:
        """A new mission: a block met on the old route is the way round now."""
        for seq in self.blocked_said:
            self.faults.blocked.pop(seq, None)
        self.blocked_said.clear()
