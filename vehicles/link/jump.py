"""A release (MAV_CMD_DO_SET_MISSION_CURRENT) that never rewinds: a retry after a lost ACK first looks at
MISSION_CURRENT, so a vehicle the first command already moved on is not sent back (issue 24, 6)."""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from vehicles.link.commands import Command
from vehicles.link.protocol import DEFAULT_TIMEOUTS, NOTHING, ProtocolTimeouts, Step, Target


class Jump(Command):
    """DO_SET_MISSION_CURRENT `seq` (the plan's number; the vehicle's is `seq - offset`), acknowledged. Before a
    re-send, a MISSION_CURRENT heard since the last send at `seq`, or past it when the vehicle was below it
    (`before`), means the command got through and only its ACK was lost: done, nothing re-sent. With no
    MISSION_CURRENT heard yet, the re-send waits one more `ack_timeout` for one."""

    def __init__(
        self,
        seq: int,
        *,
        target: Target,
        timeouts: ProtocolTimeouts = DEFAULT_TIMEOUTS,
        offset: int = 0,
        before: int | None = None,
        reason_wait: float = 0.0,
    ) -> None:
        super().__init__(
            mavlink.MAV_CMD_DO_SET_MISSION_CURRENT,
            (seq - offset, 0),
            target=target,
            timeouts=timeouts,
            reason_wait=reason_wait,
        )
        self.seq, self.before = seq, before
        self.current: int | None = None  # the last MISSION_CURRENT since the last send (plan's numbers)
        self.resends_saved = 0  # re-sends not made because MISSION_CURRENT showed the command had worked
        self._waited = False

    def reached(self, current: int) -> bool:
        """Whether a vehicle at `current` has done this release."""
        return current == self.seq or (self.before is not None and self.before < self.seq <= current)

    def receive(self, msg, now: float) -> Step:
        if msg.get_type() == "MISSION_CURRENT":
            self.current = msg.seq
        return super().receive(msg, now)

    def tick(self, now: float) -> Step:
        if self.end.finished or self._refused is not None or not self._retry.expired(now):
            return super().tick(now)
        if self.current is not None and self.reached(self.current):
            self.resends_saved += 1
            return self.end.done("MISSION_CURRENT")  # the ACK was lost, the command was not
        if self.current is None and not self._waited:
            self._waited = True  # MISSION_CURRENT comes at 1 Hz: give it one ack time before re-sending
            self._retry.arm(now, self.timeouts.ack_timeout, progress=False)
            return NOTHING
        self.current, self._waited = None, False
        return super().tick(now)
