"""The run's two clocks: mission time (the plan's seconds, scaled by --time-scale, from an epoch the run
sets at the departure) and the links' monotonic wall clock, that time-outs are counted in."""

from __future__ import annotations

from collections.abc import Callable


class RunClock:
    """Mission time from `source` (seconds, e.g. time.time) since the epoch, times `scale`; `wall` the
    links' clock. The epoch is when the clock was made until the run starts it (`start`)."""

    def __init__(self, source: Callable[[], float], wall: Callable[[], float], scale: float) -> None:
        self.source, self.wall, self.scale = source, wall, scale
        self.epoch = source()
        self.started_wall = wall()

    def now(self) -> float:
        return (self.source() - self.epoch) * self.scale

    def start(self) -> float:
        """Mission time 0 is now; returns the epoch."""
        self.epoch = self.source()
        return self.epoch

    def walled(self) -> float:
        """Wall seconds since the run began (for --max-seconds)."""
        return self.wall() - self.started_wall
