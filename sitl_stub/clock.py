"""A vehicle's simulated time since power-on: boots, the boot phase, the position estimate's readiness."""

from __future__ import annotations


class BootClock:
    """Simulated seconds, the time of the last boot and what follows from them (booting, ready)."""

    def __init__(self, *, speedup: float, boot_time: float, ready_after: float) -> None:
        self.speedup = speedup  # simulated seconds per wall second (stream rates are capped in wall time)
        self.boot_time = boot_time  # simulated seconds of MAV_STATE_BOOT
        self.ready_after = ready_after  # simulated seconds from boot to a position estimate
        self.sim_t = 0.0
        self.boot_t = 0.0
        self.boot_count = 0
        self.reboot_pending = False  # a reboot asked by command, done after its ACK has gone

    def boot(self) -> None:
        """Power on (again) now."""
        self.boot_t = self.sim_t
        self.boot_count += 1

    @property
    def booting(self) -> bool:
        """Still in MAV_STATE_BOOT: the mission store is not up, the heartbeat says so."""
        return self.sim_t - self.boot_t < self.boot_time

    @property
    def ready(self) -> bool:
        """Whether the position estimate is ready (arming and position modes need it)."""
        return not self.booting and self.sim_t - self.boot_t >= self.ready_after

    def boot_ms(self) -> int:
        """Milliseconds since boot, as time_boot_ms fields carry it."""
        return int((self.sim_t - self.boot_t) * 1000) & 0xFFFFFFFF
