"""The pymavlink `ardupilotmega` codec behind two small seams: encode a message, decode bytes.

pymavlink's `MAVLink(file)` only ever calls `file.write(buf)`; we hand it a buffer and take the
frame back, so the codec never touches a socket.

pymavlink spends 6-10 µs of pure Python on every frame, which is most of a mission upload's time
per item on our side. Unsigned MAVLink 2 frames of messages without arrays or strings (the whole
mission protocol, heartbeats, most telemetry) are therefore packed and parsed here with one
`struct` call and a C CRC, byte for byte as pymavlink does (tests/unit/test_link_fastcodec.py
compares both on every such message and on corrupted streams); everything else, and everything
when signing is on, goes through pymavlink.
"""

from __future__ import annotations

import binascii
import operator
import struct
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from vehicles.items import MissionItem
from vehicles.link.signing import SigningKey

GCS_SYSID = 255
GCS_COMPID = mavlink.MAV_COMP_ID_MISSIONPLANNER
_SIGNING_EPOCH = 1420070400  # MAVLink 2 signing timestamps count 10 µs units from 2015-01-01


_V2 = mavlink.PROTOCOL_MARKER_V2
_HEADER = struct.Struct("<BBBBBBBHB")
_CRC = struct.Struct("<H")
# MAVLink's CRC-16/MCRF4XX is CRC-CCITT with bits reflected: binascii's crc_hqx (C) over
# bit-reversed bytes, bit-reversed back, is the same checksum without a Python loop per byte.
_REV8 = bytes(int(f"{b:08b}"[::-1], 2) for b in range(256))
_REV_BYTE = tuple(bytes((_REV8[b],)) for b in range(256))


def crc16(data: bytes, crc_extra: int) -> int:
    """The MAVLink (X.25 / MCRF4XX) checksum of `data` followed by the message's CRC_EXTRA byte."""
    c = binascii.crc_hqx(_REV_BYTE[crc_extra], binascii.crc_hqx(data.translate(_REV8), 0xFFFF))
    return _REV8[c & 0xFF] << 8 | _REV8[c >> 8]


@dataclass(frozen=True, kw_only=True)
class _Plan:
    """How to pack and parse one message type with a single struct call."""

    cls: type
    msgid: int
    crc_extra: int
    unpacker: struct.Struct
    wire_values: Callable  # message -> its field values in wire order
    fields_from_wire: Callable  # unpacked tuple -> constructor arguments in declaration order


def _plan(cls) -> _Plan | None:
    if any(n != 1 for n in cls.lengths) or any(t == "char" for t in cls.fieldtypes) or not cls.ordered_fieldnames:
        return None  # arrays and strings need pymavlink's conversions
    wire = operator.attrgetter(*cls.ordered_fieldnames)
    order = operator.itemgetter(*cls.orders)
    single = len(cls.ordered_fieldnames) == 1
    return _Plan(cls=cls, msgid=cls.id, crc_extra=cls.crc_extra, unpacker=cls.unpacker,
                 wire_values=(lambda m: (wire(m),)) if single else wire,
                 fields_from_wire=(lambda t: t) if single else order)


_PLANS: Mapping[int, _Plan] = MappingProxyType(
    {msgid: plan for msgid, cls in mavlink.mavlink_map.items() if (plan := _plan(cls)) is not None})
_PLAN_OF_CLASS: Mapping[type, _Plan] = MappingProxyType({plan.cls: plan for plan in _PLANS.values()})


@dataclass(frozen=True, kw_only=True, slots=True)
class Prepacked:
    """A message whose payload is packed already: sending it costs a header and a CRC.

    A mission upload packs each item once (`pack_item`) and may send it many times; the
    pymavlink message it stands for is rebuilt from the payload when one is needed (signing).
    """

    msgid: int
    payload: bytes  # full length, untrimmed

    def get_type(self) -> str:
        return _PLANS[self.msgid].cls.msgname

    def to_message(self):
        """The pymavlink message these bytes carry."""
        plan = _PLANS[self.msgid]
        return plan.cls(*plan.fields_from_wire(plan.unpacker.unpack(self.payload)))


_ITEM_INT = _PLANS[mavlink.MAVLINK_MSG_ID_MISSION_ITEM_INT]
_NAN = float("nan")


def pack_item(item: MissionItem, target_system: int, target_component: int, mission_type: int) -> Prepacked:
    """The MISSION_ITEM_INT carrying `item`, packed (byte-equal to pymavlink packing `item.to_wire()`).

    Raises ValueError for values that do not fit the wire (x/y out of range, as `to_wire` says, a
    param beyond float32, a seq or command beyond 16 bits).
    """
    x, y = item.wire_xy()
    p1, p2, p3, p4 = item.param1, item.param2, item.param3, item.param4
    try:
        payload = _ITEM_INT.unpacker.pack(
            _NAN if p1 is None else p1, _NAN if p2 is None else p2, _NAN if p3 is None else p3,
            _NAN if p4 is None else p4, x, y, item.z, item.seq, item.command, target_system, target_component,
            item.frame, item.current, item.autocontinue, mission_type)
    except (struct.error, OverflowError) as e:
        raise ValueError(f"item {item.seq} does not fit MISSION_ITEM_INT: {e}") from None
    return Prepacked(msgid=_ITEM_INT.msgid, payload=payload)


class _Capture:
    def __init__(self) -> None:
        self.frames: list[bytes] = []

    def write(self, buf: bytes) -> None:
        self.frames.append(bytes(buf))


def _setup_signing(mav: mavlink.MAVLink, key: SigningKey | None, *, sign: bool, allow_unsigned: bool,
                   wall_time: float, link_id: int) -> None:
    if key is None:
        return
    mav.signing.secret_key = key.secret
    mav.signing.sign_outgoing = sign
    mav.signing.link_id = link_id
    mav.signing.timestamp = int(max(wall_time - _SIGNING_EPOCH, 0) * 100_000)
    if allow_unsigned:
        mav.signing.allow_unsigned_callback = lambda _mav, _msgid: True


class Encoder:
    """Packs messages as MAVLink 2 frames from one identity, signed when a key is given."""

    def __init__(self, *, sysid: int = GCS_SYSID, compid: int = GCS_COMPID, key: SigningKey | None = None,
                 wall_time: float = 0.0, link_id: int = 0) -> None:
        self._out = _Capture()
        self._mav = mavlink.MAVLink(self._out, srcSystem=sysid, srcComponent=compid)
        _setup_signing(self._mav, key, sign=True, allow_unsigned=False, wall_time=wall_time, link_id=link_id)

    @property
    def sysid(self) -> int:
        return self._mav.srcSystem

    @property
    def compid(self) -> int:
        return self._mav.srcComponent

    def encode(self, msg) -> bytes:
        """The frame for `msg` (sequence number and signature applied)."""
        signing = self._mav.signing.sign_outgoing
        if type(msg) is Prepacked:
            if signing:
                return self.encode(msg.to_message())
            plan, payload = _PLANS[msg.msgid], msg.payload
        else:
            plan = _PLAN_OF_CLASS.get(type(msg))
            if plan is None or signing:
                self._mav.send(msg)
                return self._out.frames.pop()
            payload = plan.unpacker.pack(*plan.wire_values(msg))
        payload = payload.rstrip(b"\0") or b"\0"  # MAVLink 2 trims trailing zeros, down to one byte
        mav = self._mav
        seq = mav.seq
        mav.seq = (seq + 1) & 0xFF
        head = _HEADER.pack(_V2, len(payload), 0, 0, seq, mav.srcSystem, mav.srcComponent,
                            plan.msgid & 0xFFFF, plan.msgid >> 16)
        body = head[1:] + payload
        return head[:1] + body + _CRC.pack(crc16(body, plan.crc_extra))


@dataclass(kw_only=True)
class DecodeStats:
    """What the decoder threw away, for diagnostics."""

    frames: int = 0
    bad: int = 0
    errors: dict[str, int] = field(default_factory=dict)


class Decoder:
    """Turns bytes from one peer into messages; garbage, bad CRCs and bad signatures are counted, not raised."""

    def __init__(self, *, key: SigningKey | None = None, allow_unsigned: bool = False,
                 wall_time: float = 0.0) -> None:
        self._mav = mavlink.MAVLink(_Capture(), srcSystem=GCS_SYSID, srcComponent=GCS_COMPID)
        self._mav.robust_parsing = True
        _setup_signing(self._mav, key, sign=False, allow_unsigned=allow_unsigned, wall_time=wall_time, link_id=0)
        self._unsigned = key is None  # with a key every frame's signature is pymavlink's to check
        self.stats = DecodeStats()

    def feed(self, data: bytes, *, datagram: bool = False) -> list:
        """Every valid message in `data`; frames may span calls unless `datagram` (UDP: whole frames)."""
        out = []
        pending = self._mav.buf_len()
        if datagram and pending:
            # A frame cut short in the previous datagram never continues in this one.
            self._count("truncated frame")
            self._reset()
            pending = 0
        if self._unsigned and not pending:
            out, used = self._fast(data)
            if used == len(data):
                return out
            data = data[used:]
        try:
            msgs = self._mav.parse_buffer(data) or []
        except (mavlink.MAVError, struct.error, ValueError, IndexError, TypeError, UnicodeDecodeError) as e:
            # pymavlink can raise on some malformed frames even in robust mode: drop its buffer and go on.
            self._count(type(e).__name__)
            self._reset()
            return out
        for msg in msgs:
            if msg.get_type() == "BAD_DATA":
                words = str(getattr(msg, "reason", "bad data")).split()[:3]
                self._count(" ".join(w for w in words if not w[:1].isdigit()))
                continue
            if isinstance(msg, mavlink.MAVLink_unknown):
                # An id outside the dialect has no CRC_EXTRA, so its checksum proves nothing: noise, often.
                self._count("unknown message id")
                continue
            self.stats.frames += 1
            out.append(msg)
        return out

    def _fast(self, data: bytes) -> tuple[list, int]:
        """The plain frames at the start of `data` that need no pymavlink, and how many bytes they took.

        Stops at the first byte that is not the start of a whole, unsigned MAVLink 2 frame of a
        known, array-free message with a good CRC; pymavlink then parses (or rejects) the rest,
        from a frame boundary, exactly as it would have.
        """
        out, pos, n = [], 0, len(data)
        while n - pos >= 12 and data[pos] == _V2 and data[pos + 2] == 0:
            mlen = data[pos + 1]
            end = pos + 12 + mlen
            plan = _PLANS.get(data[pos + 7] | data[pos + 8] << 8 | data[pos + 9] << 16)
            if end > n or plan is None or mlen > plan.unpacker.size:
                break
            frame = data if (pos == 0 and end == n) else data[pos:end]  # one frame a datagram: no copy
            crc = frame[-2] | frame[-1] << 8
            if crc16(frame[1:-2], plan.crc_extra) != crc:
                break
            payload = frame[10:-2]
            msg = plan.cls(*plan.fields_from_wire(plan.unpacker.unpack(payload + bytes(plan.unpacker.size - mlen))))
            h = msg._header  # the constructor's, with the message id: fill in the rest as decode() would
            h.compat_flags, h.mlen, h.seq, h.srcSystem, h.srcComponent = frame[3], mlen, frame[4], frame[5], frame[6]
            msg._msgbuf = bytearray(frame)
            msg._payload = payload
            msg._crc = crc
            out.append(msg)
            pos = end
        self.stats.frames += len(out)
        return out, pos

    def _reset(self) -> None:
        self._mav.buf = bytearray()
        self._mav.buf_index = 0
        self._mav.expected_length = mavlink.HEADER_LEN_V1 + 2

    def _count(self, why: str) -> None:
        self.stats.bad += 1
        self.stats.errors[why] = self.stats.errors.get(why, 0) + 1
