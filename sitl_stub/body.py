"""Where a vehicle is and how it moves: position, velocity, heading, speed; steps towards a target and
descents. A rover's altitude stays 0."""

from __future__ import annotations

from dataclasses import replace

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_stub import kinematics
from sitl_stub.faults import FaultState
from sitl_stub.item import Item
from sitl_stub.kinematics import Position, step_towards

C = mavlink
CLIMB_RATE, SINK_RATE, LAND_RATE = 2.5, 1.5, 1.0
MAX_SPEED = 50.0  # m/s; a hostile DO_CHANGE_SPEED cannot send a vehicle to orbit


class Body:
    """The vehicle's kinematic state; `faults` slows it (a Slow fault)."""

    def __init__(self, *, home: Position, home_amsl: float, flies: bool, cruise: float, faults: FaultState) -> None:
        self.home = home
        self.home_amsl = home_amsl  # home altitude above mean sea level
        self.flies = flies
        self.cruise = cruise  # WPNAV_SPEED / WP_SPEED
        self.faults = faults
        self.pos = home
        self.reset()

    def reset(self) -> None:
        """As at boot: on the ground where it is, still, at cruise speed."""
        self.pos = replace(self.pos, alt=0.0)  # a reboot in the air ends on the ground
        self.vel = (0.0, 0.0, 0.0)
        self.heading = 0.0
        self.speed = self.cruise

    @property
    def landed(self) -> bool:
        """On the ground: a rover always; a copter at zero relative altitude."""
        return not self.flies or self.pos.alt <= 0.05

    def set_cruise(self, value: float) -> None:
        """A new WPNAV_SPEED / WP_SPEED (ignored unless positive), in force at once."""
        if value > 0:
            self.cruise = self.speed = min(value, MAX_SPEED)

    def goto(self, target: Position, h: float, stop_short_m: float = 0.0) -> bool:
        """Step towards target; True once exactly there (never when stopping short)."""
        if not self.flies:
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
        self._moved(m)
        return m.arrived and not stop_short_m

    def descend(self, h: float) -> bool:
        """One step of a landing's descent; True while it moved."""
        moved = self.pos.alt > 0.0
        if moved:
            m = step_towards(
                self.pos, replace(self.pos, alt=0.0), dt=h, speed=0.0, climb_rate=CLIMB_RATE, sink_rate=LAND_RATE
            )
            self.pos, self.vel = m.position, (0.0, 0.0, m.vd)
        return moved

    def target_of(self, it: Item) -> Position:
        """Where a located mission item is (here when x = y = 0), altitude relative to home."""
        if it.x == 0 and it.y == 0:
            lat, lon = self.pos.lat, self.pos.lon
        else:
            lat, lon = it.x / 1e7, it.y / 1e7
        alt = it.z
        if it.frame in (C.MAV_FRAME_GLOBAL, C.MAV_FRAME_GLOBAL_INT):
            alt = it.z - self.home_amsl
        if not self.flies:
            alt = 0.0
        return Position(lat=lat, lon=lon, alt=alt)

    def _moved(self, m: kinematics.Motion) -> None:
        self.pos = m.position
        self.vel = (m.vn, m.ve, m.vd)
        if m.heading is not None:
            self.heading = m.heading
