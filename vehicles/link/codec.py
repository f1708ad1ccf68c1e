"""The pymavlink `ardupilotmega` codec behind two small seams: encode a message, decode bytes.

pymavlink's `MAVLink(file)` only ever calls `file.write(buf)`; we hand it a buffer and take the
frame back, so the codec never touches a socket.

pymavlink spends 6-10 µs of pure Python on every frame, which is most of a mission upload's time
per item on our side. MAVLink 2 frames of messages without arrays or strings (the whole mission
protocol, heartbeats, most telemetry) are therefore packed and parsed here with one `struct` call
and a C CRC, byte for byte as pymavlink does (tests/unit/test_link_fastcodec.py compares both on
every such message and on corrupted streams), signed or not; everything else goes through pymavlink.
Signatures are made and checked by `signing.SigningState` (tests/unit/test_link_signing.py compares
our signed frames with pymavlink's), never by pymavlink.
"""

from __future__ import annotations

import binascii
import operator
import struct
import time
from collections.abc import Callable, Hashable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from vehicles.items import MissionItem
from vehicles.link.signing import IFLAG_SIGNED, SIGNATURE_LEN, Rejection, SigningKey, SigningState

GCS_SYSID = 255
GCS_COMPID = mavlink.MAV_COMP_ID_MISSIONPLANNER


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

    cls: type[mavlink.MAVLink_message]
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
    return _Plan(
        cls=cls,
        msgid=cls.id,
        crc_extra=cls.crc_extra,
        unpacker=cls.unpacker,
        wire_values=(lambda m: (wire(m),)) if single else wire,
        fields_from_wire=(lambda t: t) if single else order,
    )


_PLANS: Mapping[int, _Plan] = MappingProxyType(
    {msgid: plan for msgid, cls in mavlink.mavlink_map.items() if (plan := _plan(cls)) is not None}
)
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
            _NAN if p1 is None else p1,
            _NAN if p2 is None else p2,
            _NAN if p3 is None else p3,
            _NAN if p4 is None else p4,
            x,
            y,
            item.z,
            item.seq,
            item.command,
            target_system,
            target_component,
            item.frame,
            item.current,
            item.autocontinue,
            mission_type,
        )
    except (struct.error, OverflowError) as e:
        raise ValueError(f"item {item.seq} does not fit MISSION_ITEM_INT: {e}") from None
    return Prepacked(msgid=_ITEM_INT.msgid, payload=payload)


class _Capture:
    def __init__(self) -> None:
        self.frames: list[bytes] = []

    def write(self, buf: bytes) -> None:
        self.frames.append(bytes(buf))


def _state_for(
    key: SigningKey | None, signing: SigningState | None, *, allow_unsigned: bool, wall_time: float | None, link_id: int
) -> SigningState | None:
    """The signing state given, or one for `key` alone (on a fixed wall time when one is given: tests)."""
    if signing is not None or key is None:
        return signing
    clock = (lambda: wall_time) if wall_time is not None else time.time
    return SigningState(key, link_id=link_id, allow_unsigned=allow_unsigned, wall_clock=clock)


class Encoder:
    """Packs messages as MAVLink 2 frames from one identity, signed when a key (or signing state) is given.

    Signed frames take the same struct path as unsigned ones: the header's signed flag, the CRC over
    it, then the 13-byte signature with a timestamp from the signing state's clock.
    """

    def __init__(
        self,
        *,
        sysid: int = GCS_SYSID,
        compid: int = GCS_COMPID,
        key: SigningKey | None = None,
        wall_time: float | None = None,
        link_id: int = 0,
        signing: SigningState | None = None,
    ) -> None:
        self._out = _Capture()
        self._mav = mavlink.MAVLink(self._out, srcSystem=sysid, srcComponent=compid)
        state = _state_for(key, signing, allow_unsigned=False, wall_time=wall_time, link_id=link_id)
        self._signing = state if state is not None and state.enabled else None

    @property
    def sysid(self) -> int:
        return self._mav.srcSystem

    @property
    def compid(self) -> int:
        return self._mav.srcComponent

    def encode(self, msg) -> bytes:
        """The frame for `msg` (sequence number and signature applied)."""
        signing = self._signing
        plan: _Plan | None
        if type(msg) is Prepacked:
            plan, payload = _PLANS[msg.msgid], msg.payload
        else:
            plan = _PLAN_OF_CLASS.get(type(msg))
            if plan is None:
                self._mav.send(msg)  # arrays and strings: pymavlink packs it, unsigned
                frame = self._out.frames.pop()
                return frame if signing is None else _sign(frame, msg.crc_extra, signing)
            payload = plan.unpacker.pack(*plan.wire_values(msg))
        payload = payload.rstrip(b"\0") or b"\0"  # MAVLink 2 trims trailing zeros, down to one byte
        mav = self._mav
        seq = mav.seq
        mav.seq = (seq + 1) & 0xFF
        head = _HEADER.pack(
            _V2,
            len(payload),
            0 if signing is None else IFLAG_SIGNED,
            0,
            seq,
            mav.srcSystem,
            mav.srcComponent,
            plan.msgid & 0xFFFF,
            plan.msgid >> 16,
        )
        body = head[1:] + payload
        frame = head[:1] + body + _CRC.pack(crc16(body, plan.crc_extra))
        return frame if signing is None else signing.sign(frame)


def _sign(frame: bytes, crc_extra: int, signing: SigningState) -> bytes:
    """An unsigned MAVLink 2 frame made signed: the flag set, the CRC computed again, the signature added."""
    body = bytearray(frame[1:-2])
    body[1] |= IFLAG_SIGNED
    return signing.sign(frame[:1] + bytes(body) + _CRC.pack(crc16(bytes(body), crc_extra)))


@dataclass(kw_only=True)
class DecodeStats:
    """What the decoder threw away, for diagnostics."""

    frames: int = 0
    bad: int = 0
    errors: dict[str, int] = field(default_factory=dict)


class Decoder:
    """Turns bytes into messages; garbage, bad CRCs and refused signatures are counted, not raised.

    With a signing key (or an enabled signing state) every signed frame's signature and timestamp are
    checked here, by the shared `SigningState`, and unsigned frames are refused unless `allow_unsigned`.
    pymavlink is never given the key: it would record a stream's timestamp before checking the signature,
    and it keeps its streams per decoder, i.e. per address, which lets a replay in from a new socket.
    A datagram transport can share one decoder between all its peers (no state spans datagrams).
    """

    def __init__(
        self,
        *,
        key: SigningKey | None = None,
        allow_unsigned: bool = False,
        wall_time: float | None = None,
        signing: SigningState | None = None,
    ) -> None:
        self._mav = mavlink.MAVLink(_Capture(), srcSystem=GCS_SYSID, srcComponent=GCS_COMPID)
        self._mav.robust_parsing = True
        self._signing = _state_for(key, signing, allow_unsigned=allow_unsigned, wall_time=wall_time, link_id=0)
        st = self._signing
        self._verifying = st is not None and st.enabled  # signatures are checked, not only parsed
        self._strict = self._verifying and not (allow_unsigned or st is None or st.allow_unsigned)  # unsigned refused
        self.stats = DecodeStats()

    def feed(self, data: bytes, *, datagram: bool = False, peer: Hashable | None = None) -> list:
        """Every valid message in `data`; frames may span calls unless `datagram` (UDP: whole frames).

        `peer` (where the bytes came from) is only used to name the sender of refused frames.
        """
        out: list = []
        pending = self._mav.buf_len()
        if datagram and pending:
            # A frame cut short in the previous datagram never continues in this one.
            self._count("truncated frame")
            self._reset()
            pending = 0
        if not pending:
            out, used = self._fast(data, peer)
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
            frame = bytes(msg.get_msgbuf())
            signed = frame[0] == _V2 and frame[2] & IFLAG_SIGNED
            if (signed or self._strict) and not self._admit(
                frame, signed, msg.get_srcSystem(), msg.get_srcComponent(), peer
            ):
                continue
            msg._signed = bool(signed) and self._verifying
            self.stats.frames += 1
            out.append(msg)
        return out

    def _admit(self, frame: bytes, signed: int, sysid: int, compid: int, peer: Hashable | None) -> bool:
        """The signing checks of one frame whose CRC is good: True if it is to be used."""
        st = self._signing
        if signed:
            if st is None:
                return True
            why = st.check(frame, sysid, compid)
        elif self._strict:
            why = Rejection.UNSIGNED
        else:
            return True
        if why is None:
            return True
        assert st is not None  # a frame is refused only with signing on (_strict implies it)
        st.reject(sysid, why, peer)
        self._count(why.value.split(" (")[0])
        return False

    def _fast(self, data: bytes, peer: Hashable | None) -> tuple[list, int]:
        """The plain frames at the start of `data` that need no pymavlink, and how many bytes they took.

        Stops at the first byte that is not the start of a whole MAVLink 2 frame (unsigned, or signed)
        of a known, array-free message with a good CRC; pymavlink then parses (or rejects) the rest,
        from a frame boundary, exactly as it would have. Signed frames are checked (`_admit`) and
        skipped when refused.
        """
        out, pos, n = [], 0, len(data)
        strict = self._strict
        while n - pos >= 12 and data[pos] == _V2:
            flags = data[pos + 2]
            if flags > IFLAG_SIGNED:
                break
            mlen = data[pos + 1]
            end = pos + 12 + mlen + (SIGNATURE_LEN if flags else 0)
            plan = _PLANS.get(data[pos + 7] | data[pos + 8] << 8 | data[pos + 9] << 16)
            if end > n or plan is None or mlen > plan.unpacker.size:
                break
            frame = data if (pos == 0 and end == n) else data[pos:end]  # one frame a datagram: no copy
            crc = frame[10 + mlen] | frame[11 + mlen] << 8
            if crc16(frame[1 : 10 + mlen], plan.crc_extra) != crc:
                break
            pos = end
            if (flags or strict) and not self._admit(frame, flags, frame[5], frame[6], peer):
                continue
            payload = frame[10 : 10 + mlen]
            msg = plan.cls(*plan.fields_from_wire(plan.unpacker.unpack(payload + bytes(plan.unpacker.size - mlen))))
            h = msg._header  # the constructor's, with the message id: fill in the rest as decode() would
            h.incompat_flags, h.compat_flags, h.mlen, h.seq, h.srcSystem, h.srcComponent = (
                flags,
                frame[3],
                mlen,
                frame[4],
                frame[5],
                frame[6],
            )
            msg._msgbuf = bytearray(frame)
            msg._payload = payload
            msg._crc = crc
            if flags:
                msg._signed = self._verifying
            out.append(msg)
        self.stats.frames += len(out)
        return out, pos

    def _reset(self) -> None:
        self._mav.buf = bytearray()
        self._mav.buf_index = 0
        self._mav.expected_length = mavlink.HEADER_LEN_V1 + 2

    def _count(self, why: str) -> None:
        self.stats.bad += 1
        self.stats.errors[why] = self.stats.errors.get(why, 0) + 1
