"""The pymavlink `ardupilotmega` codec behind two small seams: encode a message, decode bytes.

pymavlink's `MAVLink(file)` only ever calls `file.write(buf)`; we hand it a buffer and take the
frame back, so the codec never touches a socket.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from vehicles.link.signing import SigningKey

GCS_SYSID = 255
GCS_COMPID = mavlink.MAV_COMP_ID_MISSIONPLANNER
_SIGNING_EPOCH = 1420070400  # MAVLink 2 signing timestamps count 10 µs units from 2015-01-01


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
        self._mav.send(msg)
        return self._out.frames.pop()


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
        self.stats = DecodeStats()

    def feed(self, data: bytes, *, datagram: bool = False) -> list:
        """Every valid message in `data`; frames may span calls unless `datagram` (UDP: whole frames)."""
        out = []
        if datagram and self._mav.buf_len():
            # A frame cut short in the previous datagram never continues in this one.
            self._count("truncated frame")
            self._reset()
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

    def _reset(self) -> None:
        self._mav.buf = bytearray()
        self._mav.buf_index = 0
        self._mav.expected_length = mavlink.HEADER_LEN_V1 + 2

    def _count(self, why: str) -> None:
        self.stats.bad += 1
        self.stats.errors[why] = self.stats.errors.get(why, 0) + 1
