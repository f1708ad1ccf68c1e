"""How a vehicle moves: steps towards a target, landing, and flying what the loaded nav command asks.
Mixed into `SimVehicle`; the kind decides altitude (a rover stays at 0) and RTL."""

from __future__ import annotations

from dataclasses import replace

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_stub import kinematics
from sitl_stub.kinematics import Position, horizontal_distance, step_towards

C = mavlink
Out = tuple[int, mavlink.MAVLink_message]

CLIMB_RATE, SINK_RATE, LAND_RATE = 2.5, 1.5, 1.0


class Motion:
    """Kinematics of one vehicle in its modes (GUIDED target, landing, AUTO's nav command)."""

    def _move(self, target: Position, h: float, stop_short_m: float = 0.0) -> kinematics.Motion:
        if not self.platform.flies:
            target = replace(target, alt=0.0)
        m = step_towards(
            self.pos,
            target,
            dt=h,
            speed=self.speed * self.faults.speed_factor,
            climb_rate=CLIMB_RATE,
            sink_rate=SINK_RATE,
            stop_short_m=stop_short_m,
        )
        self.pos = m.position
        self.vel = (m.vn, m.ve, m.vd)
        if m.heading is not None:
            self.heading = m.heading
        return m

    def goto(self, target: Position, h: float, stop_short_m: float = 0.0) -> bool:
        """Step towards target; True once exactly there (never when stopping short)."""
        m = self._move(target, h, stop_short_m)
        return m.arrived and not stop_short_m

    def land(self, h: float, out: list[Out]) -> bool:
        """One step of descent; disarms on touching down, as ArduPilot does. True while descending."""
        moved = self.pos.alt > 0.0
        if moved:
            m = step_towards(
                self.pos, replace(self.pos, alt=0.0), dt=h, speed=0.0, climb_rate=CLIMB_RATE, sink_rate=LAND_RATE
            )
            self.pos, self.vel = m.position, (0.0, 0.0, m.vd)
        if self.landed and self.armed:
            self.pos = replace(self.pos, alt=0.0)
            self.disarm(out)
        return moved

    def _auto_motion(self, h: float, out: list[Out]) -> bool:
        """Fly or drive towards what the loaded nav command asks; True while moving."""
        it = self.nav_item
        if it is None or not self.nav_loaded:
            return False
        cmd, seq = it.command, self.nav_idx
        if self.nav_phase == "rtl":
            return self.platform.rtl(self, h, out)
        if cmd == C.MAV_CMD_NAV_DELAY:
            return False
        if cmd == C.MAV_CMD_NAV_TAKEOFF:
            return not self.goto(self.nav_target, h)
        if cmd == C.MAV_CMD_NAV_LAND:
            if self.nav_phase == "go":
                if self.goto(replace(self.nav_target, alt=self.pos.alt), h):
                    self.nav_phase = "descend"
                return True
            return self.land(h, out)
        if self.nav_phase != "go":
            return False
        target = self.nav_target
        short = self.faults.blocked.get(seq, 0.0)
        arrived = self.goto(target, h, short)
        if short:
            remaining = horizontal_distance(self.pos, target)
            if remaining <= short + 0.01 and seq not in self.blocked_said:
                self.blocked_said.add(seq)
                out.append(self.text(C.MAV_SEVERITY_WARNING, f"Way blocked: stopped {remaining:.0f}m short of #{seq}"))
        elif arrived:
            self.nav_phase = "hold"
            self.nav_timer = self.sim_t
            said = self.platform.arrived_text(it, seq)
            if said is not None:
                self.narrate(out, C.MAV_SEVERITY_INFO, said)
            return False
        return True
