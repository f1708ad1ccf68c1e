"""The run's two clocks: mission time (the plan's seconds, scaled by --time-scale, from an epoch the run
sets at the departure) and the links' monotonic wall clock, that link time-outs are floored in.

Mission time is 0 until the departure (the start sequence's records all say 0: none is stamped later
than the first of the mission's), runs from the epoch, and stops at the course's end (`stop`), so that
the records of making the fleet safe afterwards are never earlier than the finished one."""

from __future__ import annotations

from collections.abc import Callable


class RunClock:
    """Mission time from `source` (seconds, e.g. time.time) since the epoch, times `scale`; `wall` the
    links' clock. The epoch is when the clock was made until the run starts it (`start`) or a resume
    restores it (`restore`)."""

    def __init__(self, source: Callable[[], float], wall: Callable[[], float], scale: float) -> None:
        self.source, self.wall, self.scale = source, wall, scale
        self.epoch = source()
        self.started_wall = wall()
        self.running = False
        self.stopped: float | None = None  # the mission time it stopped at

    def now(self) -> float:
        if self.stopped is not None:
            return self.stopped
        if not self.running:
            return 0.0
        return (self.source() - self.epoch) * self.scale

    def start(self) -> float:
        """Mission time 0 is now; returns the epoch."""
        self.epoch, self.running, self.stopped = self.source(), True, None
        return self.epoch

    def restore(self, epoch: float) -> None:
        """A resumed run's epoch (from its journal): mission time runs on from it."""
        self.epoch, self.running, self.stopped = epoch, True, None

    def stop(self, at: float | None = None) -> None:
        """The course has ended (at mission time `at`, or now): mission time stays there."""
        if self.stopped is None:
            self.stopped = self.now() if at is None else at

    def walled(self) -> float:
        """Wall seconds since the run began (for --max-seconds)."""
        return self.wall() - self.started_wall
