"""The PARAM protocol as sans-IO operations: read named parameters, set one, list them all.

A vehicle answers PARAM_REQUEST_READ, PARAM_SET and PARAM_REQUEST_LIST with PARAM_VALUE. ArduPilot sends an
integer's value cast to a float; PX4 copies its bytes into the float (`bytewise`, MAVLink's
PARAM_ENCODE_BYTEWISE), so each operation is told which."""

from __future__ import annotations

import math
import struct
from collections.abc import Iterable
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from vehicles.link.protocol import DEFAULT_TIMEOUTS, NOTHING, Ending, ProtocolTimeouts, Retrier, Step, Target

# struct formats of the integer types a PARAM_VALUE carries bytewise (little-endian, from the float's first byte)
_INT_FORMATS = {
    mavlink.MAV_PARAM_TYPE_UINT8: "<B",
    mavlink.MAV_PARAM_TYPE_INT8: "<b",
    mavlink.MAV_PARAM_TYPE_UINT16: "<H",
    mavlink.MAV_PARAM_TYPE_INT16: "<h",
    mavlink.MAV_PARAM_TYPE_UINT32: "<I",
    mavlink.MAV_PARAM_TYPE_INT32: "<i",
}
NAME_MOST = 16  # param_id is char[16]


@dataclass(frozen=True, kw_only=True)
class ParamValue:
    """One parameter as the vehicle holds it: an int for the integer types, else a float."""

    name: str
    value: int | float
    type: int  # MAV_PARAM_TYPE
    index: int
    count: int


def decode(value: float, ptype: int, *, bytewise: bool) -> int | float:
    """A PARAM_VALUE's value as the number the vehicle holds."""
    fmt = _INT_FORMATS.get(ptype)
    if fmt is None:
        return float(value)
    if bytewise:
        raw = struct.pack("<f", value)
        return struct.unpack_from(fmt, raw)[0]
    return int(value) if math.isfinite(value) else 0


def encode(value: float, ptype: int, *, bytewise: bool) -> float:
    """The float a PARAM_SET carries for `value` of type `ptype`."""
    fmt = _INT_FORMATS.get(ptype)
    if fmt is None:
        return float(value)
    if not bytewise:
        return float(int(value))
    raw = struct.pack(fmt, int(value)).ljust(4, b"\x00")
    return struct.unpack("<f", raw)[0]


def _value(msg, bytewise: bool) -> ParamValue:
    name = msg.param_id if isinstance(msg.param_id, str) else bytes(msg.param_id).decode("ascii", "replace")
    name = name.rstrip("\x00")
    return ParamValue(
        name=name,
        value=decode(msg.param_value, msg.param_type, bytewise=bytewise),
        type=msg.param_type,
        index=msg.param_index,
        count=msg.param_count,
    )


def check_name(name: str) -> str:
    """A parameter name as the wire carries it (upper case, at most 16 ASCII characters); ValueError if not."""
    if not name or len(name) > NAME_MOST or not name.isascii() or not name.replace("_", "").isalnum():
        raise ValueError(f"not a parameter name: {name!r} (up to {NAME_MOST} letters, digits and _)")
    return name.upper()


class ReadParams:
    """PARAM_REQUEST_READ for each name, the unanswered ones asked again every `item_timeout`; after `tries`
    rounds with no new answer, done with what came: a name the vehicle has not is None (ArduPilot does not
    answer for it)."""

    name = "param_read"

    def __init__(
        self,
        names: Iterable[str],
        *,
        target: Target,
        timeouts: ProtocolTimeouts = DEFAULT_TIMEOUTS,
        bytewise: bool = False,
        tries: int = 3,
    ) -> None:
        self.names = tuple(dict.fromkeys(check_name(n) for n in names))
        self.target, self.timeouts, self.bytewise = target, timeouts, bytewise
        self.values: dict[str, ParamValue | None] = dict.fromkeys(self.names)
        self.end = Ending(self.name)
        self._retry = Retrier(retries=max(0, tries - 1))

    def _asks(self) -> tuple:
        return tuple(
            mavlink.MAVLink_param_request_read_message(self.target.system, self.target.component, n.encode("ascii"), -1)
            for n, v in self.values.items()
            if v is None
        )

    def start(self, now: float) -> Step:
        if not self.names:
            return self.end.done({})
        self._retry.arm(now, self.timeouts.item_timeout)
        return Step(send=self._asks())

    def receive(self, msg, now: float) -> Step:
        if self.end.finished or msg.get_type() != "PARAM_VALUE":
            return NOTHING
        got = _value(msg, self.bytewise)
        if got.name not in self.values or self.values[got.name] is not None:
            return NOTHING
        self.values[got.name] = got
        if all(v is not None for v in self.values.values()):
            return self.end.done(dict(self.values))
        self._retry.arm(now, self.timeouts.item_timeout)  # an answer: the others may be on their way
        return NOTHING

    def tick(self, now: float) -> Step:
        if self.end.finished or not self._retry.expired(now):
            return NOTHING
        if not self._retry.spend():
            return self.end.done(dict(self.values))
        self._retry.arm(now, self.timeouts.item_timeout, progress=False)
        return Step(send=self._asks())


class SetParam:
    """PARAM_SET, resent until a PARAM_VALUE of that name comes: done with the value in force, refused when
    the vehicle keeps another value (a read-only parameter, one out of its range)."""

    name = "param_set"

    def __init__(
        self,
        param: str,
        value: float,
        ptype: int,
        *,
        target: Target,
        timeouts: ProtocolTimeouts = DEFAULT_TIMEOUTS,
        bytewise: bool = False,
    ) -> None:
        if not math.isfinite(value):
            raise ValueError(f"{param}: a parameter's value must be a finite number, not {value}")
        self.param, self.value, self.ptype = check_name(param), value, ptype
        self.target, self.timeouts, self.bytewise = target, timeouts, bytewise
        self.end = Ending(self.name)
        self._retry = Retrier(retries=timeouts.retries)

    def _msg(self):
        wire = encode(self.value, self.ptype, bytewise=self.bytewise)
        return mavlink.MAVLink_param_set_message(
            self.target.system, self.target.component, self.param.encode("ascii"), wire, self.ptype
        )

    def start(self, now: float) -> Step:
        self._retry.arm(now, self.timeouts.ack_timeout)
        return Step(send=(self._msg(),))

    def receive(self, msg, now: float) -> Step:
        if self.end.finished or msg.get_type() != "PARAM_VALUE":
            return NOTHING
        got = _value(msg, self.bytewise)
        if got.name != self.param:
            return NOTHING
        wanted = decode(encode(self.value, self.ptype, bytewise=False), self.ptype, bytewise=False)
        if math.isclose(got.value, wanted, rel_tol=1e-6, abs_tol=1e-6):
            return self.end.done(got)
        return self.end.refused(
            f"vehicle {self.target.system} kept {self.param} = {got.value:g} (asked {wanted:g})", result=None
        )

    def tick(self, now: float) -> Step:
        if self.end.finished or not self._retry.expired(now):
            return NOTHING
        if not self._retry.spend():
            return self.end.timed_out(
                f"vehicle {self.target.system} did not confirm {self.param} (no PARAM_VALUE after "
                f"{self.timeouts.retries + 1} PARAM_SET)"
            )
        self._retry.arm(now, self.timeouts.ack_timeout, progress=False)
        return Step(send=(self._msg(),))


class ListParams:
    """PARAM_REQUEST_LIST, then the indexes that did not come asked one by one (PARAM_REQUEST_READ by index);
    done with every parameter by name."""

    name = "param_list"

    def __init__(
        self, *, target: Target, timeouts: ProtocolTimeouts = DEFAULT_TIMEOUTS, bytewise: bool = False
    ) -> None:
        self.target, self.timeouts, self.bytewise = target, timeouts, bytewise
        self.end = Ending(self.name)
        self.count: int | None = None
        self._by_index: dict[int, ParamValue] = {}
        self._retry = Retrier(retries=timeouts.item_retries)

    def _ask_all(self) -> Step:
        return Step(send=(mavlink.MAVLink_param_request_list_message(self.target.system, self.target.component),))

    def start(self, now: float) -> Step:
        self._retry.arm(now, self.timeouts.ack_timeout)
        return self._ask_all()

    def _done(self) -> Step:
        return self.end.done({p.name: p for p in sorted(self._by_index.values(), key=lambda p: p.index)})

    def receive(self, msg, now: float) -> Step:
        if self.end.finished or msg.get_type() != "PARAM_VALUE":
            return NOTHING
        got = _value(msg, self.bytewise)
        if self.count is None:
            self.count = got.count
        if 0 <= got.index < self.count:
            self._by_index[got.index] = got
        if len(self._by_index) >= self.count:
            return self._done()
        self._retry.arm(now, self.timeouts.item_timeout)
        return NOTHING

    def tick(self, now: float) -> Step:
        if self.end.finished or not self._retry.expired(now):
            return NOTHING
        if not self._retry.spend():
            have = len(self._by_index)
            return self.end.timed_out(
                f"vehicle {self.target.system} sent {have} of {self.count if self.count is not None else '?'} "
                "parameters"
            )
        self._retry.arm(now, self.timeouts.item_timeout if self.count else self.timeouts.ack_timeout, progress=False)
        if self.count is None:
            return self._ask_all()
        missing = [i for i in range(self.count) if i not in self._by_index][:10]  # a few at a time, not a flood
        return Step(
            send=tuple(
                mavlink.MAVLink_param_request_read_message(self.target.system, self.target.component, b"", i)
                for i in missing
            )
        )
