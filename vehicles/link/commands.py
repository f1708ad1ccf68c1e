"""Commands to a vehicle as sans-IO operations: COMMAND_LONG with retries, arming, modes, current item.

Four small state machines that share one retry and refusal vocabulary; a little over 400 lines together."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from vehicles.link.protocol import (
    DEFAULT_TIMEOUTS,
    NOTHING,
    Ending,
    Failed,
    Progress,
    ProtocolTimeouts,
    Retrier,
    Step,
    Target,
    enum_name,
)

# ArduPilot's ("PreArm: …", "Flight mode change failed") and PX4's ("Arming denied: …", "Preflight Fail: …",
# "Mission start denied! …", "Switching to Mission is currently not possible") words for a refusal
_REASON_PREFIXES = (
    "Arm",
    "PreArm",
    "Disarm",
    "Mode",
    "Flight mode",
    "No Mission",
    "Preflight",
    "Mission start",
    "Mission rejected",
    "Switching to",
    "Takeoff denied",
    "Command denied",
    "Not possible",
)
_ARM_FORCE_MAGIC = 21196  # ArduPilot's "force" value for param2 of COMPONENT_ARM_DISARM


def _reason(msg) -> str | None:
    """The text of a STATUSTEXT that explains a refusal (ArduPilot's "Arm: ..." and friends)."""
    # INFO and DEBUG are news, not reasons (PX4 says "Armed by external command" at INFO)
    if msg.get_type() != "STATUSTEXT" or msg.severity > mavlink.MAV_SEVERITY_NOTICE:
        return None
    text = msg.text if isinstance(msg.text, str) else bytes(msg.text).decode("utf-8", "replace")
    text = text.rstrip("\x00").strip()
    return text if text.startswith(_REASON_PREFIXES) else None


@dataclass(frozen=True, kw_only=True)
class _Refusal:
    """A refusing ack, held until `until` for the STATUSTEXT explaining it: ArduPilot sends it just after."""

    result: str
    until: float

    def end(self, end: Ending, refused: str, reason: str | None) -> Step:
        """End the operation with this refusal; `refused` says who refused what ("vehicle 1 refused arm")."""
        why = f" ({reason})" if reason else ""
        return end.refused(f"{refused}: {self.result}{why}", result=self.result, reason=reason)


class Command:
    """One COMMAND_LONG, resent with a rising `confirmation` until its COMMAND_ACK comes; a refusal waits
    `item_timeout` for the vehicle's reason."""

    def __init__(
        self,
        command: int,
        params: Sequence[float] = (),
        *,
        target: Target,
        timeouts: ProtocolTimeouts = DEFAULT_TIMEOUTS,
        name: str | None = None,
        reason_wait: float = 0.0,
    ) -> None:
        """`reason_wait`: seconds a refusal waits for the STATUSTEXT explaining it, if longer than the item
        time-out (PX4's comes with its telemetry, after the ack)."""
        if len(params) > 7:
            raise ValueError("COMMAND_LONG has 7 params")
        self.command = command
        self.params = tuple(float(p) for p in params) + (0.0,) * (7 - len(params))
        self.target, self.timeouts = target, timeouts
        self.name = name or enum_name("MAV_CMD", command)
        self.reason_wait = max(timeouts.item_timeout, reason_wait)
        self.reason: str | None = None
        self.end = Ending(self.name)
        self._refused: _Refusal | None = None
        self._confirmation = 0
        self._retry = Retrier(retries=timeouts.retries)

    def _msg(self):
        return mavlink.MAVLink_command_long_message(
            self.target.system, self.target.component, self.command, self._confirmation, *self.params
        )

    def start(self, now: float) -> Step:
        self._retry.arm(now, self.timeouts.ack_timeout)
        return Step(send=(self._msg(),))

    def receive(self, msg, now: float) -> Step:
        if self.end.finished:
            return NOTHING
        reason = _reason(msg)
        if reason:
            self.reason = reason
            return self._refusal(now) if self._refused is not None else NOTHING
        if self._refused is not None:
            return NOTHING
        if msg.get_type() != "COMMAND_ACK" or msg.command != self.command:
            return NOTHING
        if msg.result == mavlink.MAV_RESULT_IN_PROGRESS:
            self._retry.arm(now, self.timeouts.ack_timeout * (self.timeouts.retries + 1))
            return NOTHING
        name = enum_name("MAV_RESULT", msg.result)
        if msg.result == mavlink.MAV_RESULT_ACCEPTED:
            return self.end.done(name)
        self._refused = _Refusal(result=name, until=now + self.reason_wait)
        return self._refusal(now) if self.reason else NOTHING

    def _refusal(self, now: float) -> Step:
        assert self._refused is not None  # called once a refusing ack came
        return self._refused.end(self.end, f"vehicle {self.target.system} refused {self.name}", self.reason)

    def tick(self, now: float) -> Step:
        if self._refused is not None and not self.end.finished:
            return self._refusal(now) if now >= self._refused.until else NOTHING
        if self.end.finished or not self._retry.expired(now):
            return NOTHING
        if not self._retry.spend():
            return self.end.timed_out(
                f"vehicle {self.target.system}: no COMMAND_ACK to {self.name} ({self._retry.retries} retries)"
            )
        self._confirmation = min(self._confirmation + 1, 255)
        self._retry.arm(now, self.timeouts.ack_timeout, progress=False)
        return Step(send=(self._msg(),))


class Arm:
    """Arm or disarm; a refusal is retried until `arm_timeout`, then reported with its reason."""

    _RETRYABLE = frozenset(
        enum_name("MAV_RESULT", r)
        for r in (mavlink.MAV_RESULT_FAILED, mavlink.MAV_RESULT_TEMPORARILY_REJECTED, mavlink.MAV_RESULT_DENIED)
    )

    def __init__(
        self, arm: bool = True, *, target: Target, timeouts: ProtocolTimeouts = DEFAULT_TIMEOUTS, force: bool = False
    ) -> None:
        self.arm, self.target, self.timeouts = arm, target, timeouts
        self.name = "arm" if arm else "disarm"
        self._params = (1.0 if arm else 0.0, float(_ARM_FORCE_MAGIC) if force else 0.0)
        self.end = Ending(self.name)
        self.attempts = 0
        self.reason: str | None = None
        self._inner: Command | None = None
        self._give_up = 0.0
        self._next_attempt: float | None = None

    def _attempt(self, now: float) -> Step:
        self.attempts += 1
        self._next_attempt = None
        self._inner = Command(
            mavlink.MAV_CMD_COMPONENT_ARM_DISARM,
            self._params,
            target=self.target,
            timeouts=self.timeouts,
            name=self.name,
        )
        self._inner.reason = self.reason
        return self._inner.start(now)

    def start(self, now: float) -> Step:
        self._give_up = now + self.timeouts.arm_timeout
        return self._attempt(now)

    def _filter(self, step: Step, now: float) -> Step:
        out = Step(send=step.send)
        for ev in step.events:
            retryable = isinstance(ev, Failed) and ev.kind == "rejected" and ev.result in self._RETRYABLE
            if retryable and now + self.timeouts.arm_retry_interval < self._give_up:
                self._next_attempt = now + self.timeouts.arm_retry_interval
            elif isinstance(ev, Failed) and ev.kind == "rejected":
                why = f" ({self.reason})" if self.reason else ""
                out += self.end.refused(
                    f"vehicle {self.target.system} refused to {self.name} after {self.attempts} attempts: "
                    f"{ev.result}{why}",
                    result=ev.result,
                    reason=self.reason,
                )
            else:
                assert not isinstance(ev, Progress)  # a Command reports only its end
                out += self.end.report(ev)
        return out

    def receive(self, msg, now: float) -> Step:
        if self.end.finished:
            return NOTHING
        reason = _reason(msg)
        if reason:
            self.reason = reason
        if self._inner is None or self._inner.end.finished:
            return NOTHING
        return self._filter(self._inner.receive(msg, now), now)

    def tick(self, now: float) -> Step:
        if self.end.finished:
            return NOTHING
        if self._next_attempt is not None:
            return self._attempt(now) if now >= self._next_attempt else NOTHING
        assert self._inner is not None
        return self._filter(self._inner.tick(now), now)


# PX4 answers a mode it will not take with TEMPORARILY_REJECTED ("Switching to Offboard is currently not available")
_MODE_REFUSED = (mavlink.MAV_RESULT_DENIED, mavlink.MAV_RESULT_FAILED, mavlink.MAV_RESULT_TEMPORARILY_REJECTED)


class SetMode:
    """Change the flight mode: SET_MODE (never acked on ArduPilot) plus MAV_CMD_DO_SET_MODE;
    done when the vehicle's heartbeat shows the new custom_mode. `mode_name` names a custom_mode the
    vehicle's way (its firmware and kind) in what the operator reads."""

    name = "set_mode"

    def __init__(
        self,
        custom_mode: int,
        *,
        target: Target,
        timeouts: ProtocolTimeouts = DEFAULT_TIMEOUTS,
        label: str | None = None,
        mode_name: Callable[[int], str] = str,
        params: tuple[float, float, float] | None = None,
        reason_wait: float = 0.0,
    ) -> None:
        self.custom_mode, self.target, self.timeouts = custom_mode, target, timeouts
        self.reason_wait = max(timeouts.item_timeout, reason_wait)
        # DO_SET_MODE's param1..3: ArduPilot takes custom_mode whole in param2, PX4 its main and sub mode
        self.params = params or (float(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(custom_mode), 0.0)
        self.mode_name = mode_name
        self.label = label or mode_name(custom_mode)
        self.reason: str | None = None
        self.seen_mode: int | None = None
        self.end = Ending(self.name)
        self._refused: _Refusal | None = None
        self._retry = Retrier(retries=timeouts.retries)

    def _msgs(self) -> tuple:
        flag = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        t = self.target
        return (
            mavlink.MAVLink_set_mode_message(t.system, flag, self.custom_mode),
            mavlink.MAVLink_command_long_message(
                t.system, t.component, mavlink.MAV_CMD_DO_SET_MODE, 0, *self.params, 0, 0, 0, 0
            ),
        )

    def start(self, now: float) -> Step:
        self._retry.arm(now, self.timeouts.ack_timeout)
        return Step(send=self._msgs())

    def receive(self, msg, now: float) -> Step:
        if self.end.finished:
            return NOTHING
        reason = _reason(msg)
        if reason:
            self.reason = reason
        kind = msg.get_type()
        if kind == "HEARTBEAT" and msg.get_srcComponent() == self.target.component:
            self.seen_mode = msg.custom_mode
            if msg.custom_mode == self.custom_mode:
                return self.end.done(self.label)
        elif (
            kind == "COMMAND_ACK"
            and msg.command == mavlink.MAV_CMD_DO_SET_MODE
            and self._refused is None
            and msg.result in _MODE_REFUSED
        ):
            self._refused = _Refusal(result=enum_name("MAV_RESULT", msg.result), until=now + self.reason_wait)
        if self._refused is not None and self.reason:
            return self._refusal()
        return NOTHING

    def _refusal(self) -> Step:
        assert self._refused is not None  # called once a refusing ack came
        return self._refused.end(self.end, f"vehicle {self.target.system} refused mode {self.label}", self.reason)

    def tick(self, now: float) -> Step:
        if self._refused is not None and not self.end.finished:
            return self._refusal() if now >= self._refused.until else NOTHING
        if self.end.finished or not self._retry.expired(now):
            return NOTHING
        if not self._retry.spend():
            still = f" (still in mode {self.mode_name(self.seen_mode)})" if self.seen_mode is not None else ""
            still += f": {self.reason}" if self.reason else ""
            return self.end.timed_out(
                f"vehicle {self.target.system} did not switch to mode {self.label}{still}", reason=self.reason
            )
        self._retry.arm(now, self.timeouts.ack_timeout, progress=False)
        return Step(send=self._msgs())


class SetCurrent:
    """Make `seq` the current item: MAV_CMD_DO_SET_MISSION_CURRENT, falling back to MISSION_SET_CURRENT
    when the command is unsupported or unanswered; done when MISSION_CURRENT shows `seq`."""

    name = "set_current"

    def __init__(
        self,
        seq: int,
        *,
        target: Target,
        timeouts: ProtocolTimeouts = DEFAULT_TIMEOUTS,
        offset: int = 0,
        before: int | None = None,
        legacy: bool = False,
    ) -> None:
        """`seq` is the plan's number; the vehicle's is `seq - offset` (its MISSION_CURRENT arrives renumbered
        by the link, in the plan's numbers). `before`: the current item when asked; from below, a
        MISSION_CURRENT past `seq` is done too (PX4 runs a DO item at once and shows the one after it).
        `legacy`: the vehicle has not the command; MISSION_SET_CURRENT goes out at once."""
        self.seq, self.target, self.timeouts = seq, target, timeouts
        self.wire_seq = seq - offset
        self.before = before
        self.legacy = legacy
        self.end = Ending(self.name)
        self._retry = Retrier(retries=timeouts.retries)

    def _command(self):
        t = self.target
        return mavlink.MAVLink_command_long_message(
            t.system, t.component, mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, 0, self.wire_seq, 0, 0, 0, 0, 0, 0
        )

    def _legacy(self):
        return mavlink.MAVLink_mission_set_current_message(self.target.system, self.target.component, self.wire_seq)

    def start(self, now: float) -> Step:
        self._retry.arm(now, self.timeouts.ack_timeout)
        return Step(send=(self._legacy() if self.legacy else self._command(),))

    def receive(self, msg, now: float) -> Step:
        if self.end.finished:
            return NOTHING
        kind = msg.get_type()
        passed = self.before is not None and self.before < self.seq < msg.seq if kind == "MISSION_CURRENT" else False
        if kind == "MISSION_CURRENT" and (msg.seq == self.seq or passed):
            return self.end.done(self.seq)
        if kind == "COMMAND_ACK" and msg.command == mavlink.MAV_CMD_DO_SET_MISSION_CURRENT:
            if msg.result == mavlink.MAV_RESULT_UNSUPPORTED and not self.legacy:
                self.legacy = True
                self._retry.arm(now, self.timeouts.ack_timeout)
                return Step(send=(self._legacy(),))
            if msg.result in (mavlink.MAV_RESULT_DENIED, mavlink.MAV_RESULT_FAILED):
                name = enum_name("MAV_RESULT", msg.result)
                return self.end.refused(
                    f"vehicle {self.target.system} refused current item {self.seq}: {name}", result=name
                )
        return NOTHING

    def tick(self, now: float) -> Step:
        if self.end.finished or not self._retry.expired(now):
            return NOTHING
        if not self._retry.spend():
            return self.end.timed_out(f"vehicle {self.target.system}: MISSION_CURRENT never showed item {self.seq}")
        self._retry.arm(now, self.timeouts.ack_timeout, progress=False)
        if not self.legacy:
            # No answer to the command: an older autopilot may only know the legacy message.
            self.legacy = True
        return Step(send=(self._legacy(),))
