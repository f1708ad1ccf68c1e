"""The battery: drained while flying or driving (and by a BatteryDrain fault), with ArduPilot's warnings."""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_stub.faults import FaultState
from sitl_stub.voice import Voice
from sitl_stub.wire import Out

C = mavlink
BATTERY_WARNINGS = ((20.0, "Battery 1 is low"), (10.0, "Battery 1 is critical"))


class Battery:
    """Charge in percent and the lowest warning said since boot."""

    def __init__(self, *, drain: float, faults: FaultState, voice: Voice) -> None:
        self.drain = drain  # % per second while it moves
        self.faults = faults
        self.voice = voice
        self.level = 100.0
        self.warned = 100.0

    def step(self, h: float, working: bool, out: list[Out]) -> bool:
        """Drain for `h` seconds; True when the level has just fallen through the failsafe (10 %)."""
        rate = (self.drain if working else 0.0) + self.faults.drain
        self.level = max(0.0, self.level - rate * h)
        failsafe = False
        for level, text in BATTERY_WARNINGS:
            if self.level <= level < self.warned:
                self.warned = level
                out.append(self.voice.text(C.MAV_SEVERITY_CRITICAL if level < 20 else C.MAV_SEVERITY_WARNING, text))
                failsafe = failsafe or level < 20
        return failsafe
