"""The codec's struct fast paths give byte for byte what pymavlink gives, and reject what it rejects.

Every array-free message of the dialect is packed by our encoder and by pymavlink and the frames
compared; parsed frames are compared with pymavlink's parse; random and corrupted streams are fed
to our decoder and to one that never takes the fast path, and must give the same messages and
the same count of bad frames.
"""

from __future__ import annotations

import math
import struct

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from vehicles.items import MissionItem
from vehicles.link.codec import _PLANS, Decoder, Encoder, crc16, pack_item
from vehicles.link.signing import SigningKey

PLANS = sorted(_PLANS.values(), key=lambda p: p.msgid)
_INTS = {
    "int8_t": (-128, 127),
    "uint8_t": (0, 255),
    "int16_t": (-(2**15), 2**15 - 1),
    "uint16_t": (0, 2**16 - 1),
    "int32_t": (-(2**31), 2**31 - 1),
    "uint32_t": (0, 2**32 - 1),
    "int64_t": (-(2**63), 2**63 - 1),
    "uint64_t": (0, 2**64 - 1),
}


class _PymavlinkDecoder(Decoder):
    """The decoder as it was: every byte through pymavlink's parser."""

    def _fast(self, data: bytes, peer=None) -> tuple[list, int]:
        return [], 0


class _Frames:
    """pymavlink's own encoder, as the reference."""

    def __init__(self, sysid: int = 1, compid: int = 1) -> None:
        self.frames: list[bytes] = []
        self.mav = mavlink.MAVLink(self, srcSystem=sysid, srcComponent=compid)

    def write(self, buf: bytes) -> None:
        self.frames.append(bytes(buf))

    def encode(self, msg) -> bytes:
        self.mav.send(msg)
        return self.frames.pop()


def _value(kind: str):
    if kind in ("float", "double"):
        # Mostly zeros (trimmed off MAVLink 2 payloads), some NaN and infinities.
        return st.one_of(st.just(0.0), st.floats(width=32 if kind == "float" else 64))
    lo, hi = _INTS[kind]
    return st.one_of(st.just(0), st.integers(lo, hi))


@st.composite
def messages(draw):
    plan = draw(st.sampled_from(PLANS))
    cls = plan.cls
    kinds = dict(zip(cls.ordered_fieldnames, cls.unpacker.format[1:], strict=True))
    codes = {
        "f": "float",
        "d": "double",
        "b": "int8_t",
        "B": "uint8_t",
        "h": "int16_t",
        "H": "uint16_t",
        "i": "int32_t",
        "I": "uint32_t",
        "q": "int64_t",
        "Q": "uint64_t",
    }
    values = [draw(_value(codes[kinds[name]])) for name in cls.fieldnames]
    return cls(*values)


def _fields(msg) -> dict:
    return {k: ("nan" if isinstance(v, float) and math.isnan(v) else v) for k, v in msg.to_dict().items()}


def _header(msg) -> tuple:
    h = msg.get_header()
    return (h.msgId, h.incompat_flags, h.compat_flags, h.mlen, h.seq, h.srcSystem, h.srcComponent)


def test_every_array_free_message_type_has_a_fast_path():
    assert len(PLANS) > 150
    for name in (
        "MISSION_ITEM_INT",
        "MISSION_REQUEST_INT",
        "MISSION_REQUEST",
        "MISSION_ACK",
        "MISSION_COUNT",
        "HEARTBEAT",
        "GLOBAL_POSITION_INT",
        "COMMAND_LONG",
        "COMMAND_ACK",
        "MISSION_CURRENT",
    ):
        assert getattr(mavlink, f"MAVLINK_MSG_ID_{name}") in _PLANS, name
    assert mavlink.MAVLINK_MSG_ID_STATUSTEXT not in _PLANS  # strings stay with pymavlink


@settings(max_examples=300, deadline=None)
@given(data=st.binary(max_size=300), extra=st.integers(0, 255))
def test_crc_is_pymavlinks_x25(data, extra):
    ref = mavlink.x25crc(data)
    ref.accumulate(bytes((extra,)))
    assert crc16(data, extra) == ref.crc


@settings(max_examples=600, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(msg=messages(), seq=st.integers(0, 255))
def test_frames_are_byte_equal_to_pymavlinks_and_parse_to_the_same_message(msg, seq):
    ours, ref = Encoder(sysid=7, compid=42), _Frames(7, 42)
    ours._mav.seq = ref.mav.seq = seq
    frame = ours.encode(msg)
    assert frame == ref.encode(msg)
    assert ours._mav.seq == ref.mav.seq
    (fast,) = Decoder().feed(frame, datagram=True)
    (slow,) = _PymavlinkDecoder().feed(frame, datagram=True)
    assert type(fast) is type(slow)
    assert _fields(fast) == _fields(slow) and _header(fast) == _header(slow)
    assert bytes(fast.get_msgbuf()) == bytes(slow.get_msgbuf()) == frame
    assert fast.get_crc() == slow.get_crc()


def _mission_stream(seed: int) -> list[bytes]:
    enc = Encoder(sysid=1, compid=1)
    enc._mav.seq = seed % 256
    return [
        enc.encode(m)
        for m in (
            mavlink.MAVLink_mission_request_int_message(255, 190, seed % 100, 0),
            mavlink.MAVLink_mission_ack_message(255, 190, 0, 0),
            mavlink.MAVLink_mission_request_message(255, 190, 3, 0),
            mavlink.MAVLink_statustext_message(6, b"hello"),  # not on the fast path
            mavlink.MAVLink_heartbeat_message(2, 3, 81, 4, 3, 3),
        )
    ]


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 10**6),
    order=st.permutations(range(5)),
    cut=st.integers(0, 60),
    junk=st.binary(max_size=30),
    flips=st.lists(st.tuples(st.integers(0, 10**4), st.integers(0, 7)), max_size=3),
    datagram=st.booleans(),
    split=st.integers(1, 200),
)
def test_random_and_corrupted_streams_decode_exactly_as_with_pymavlink_alone(
    seed, order, cut, junk, flips, datagram, split
):
    frames = _mission_stream(seed)
    stream = bytearray(b"".join(frames[i] for i in order) + junk)
    del stream[len(stream) - min(cut, len(stream)) :]
    for pos, bit in flips:
        if stream:
            stream[pos % len(stream)] ^= 1 << bit
    chunks = [bytes(stream)] if datagram else [bytes(stream[i : i + split]) for i in range(0, len(stream), split)]
    fast, slow = Decoder(), _PymavlinkDecoder()
    got = [(_fields(m), _header(m)) for c in chunks for m in fast.feed(c, datagram=datagram)]
    want = [(_fields(m), _header(m)) for c in chunks for m in slow.feed(c, datagram=datagram)]
    assert got == want
    assert (fast.stats.frames, fast.stats.bad, fast.stats.errors) == (
        slow.stats.frames,
        slow.stats.bad,
        slow.stats.errors,
    )


def test_every_single_bit_error_in_a_mission_request_is_rejected():
    frame = _mission_stream(5)[0]
    for i in range(len(frame)):
        for bit in range(8):
            corrupt = bytearray(frame)
            corrupt[i] ^= 1 << bit
            dec = Decoder()
            assert dec.feed(bytes(corrupt), datagram=True) == [], (i, bit)
            assert dec.stats.frames == 0
    assert [m.seq for m in Decoder().feed(frame, datagram=True)] == [5]


items = st.builds(
    MissionItem,
    seq=st.integers(0, 65535),
    command=st.integers(0, 65535),
    frame=st.sampled_from([0, 3, 6, 1, 2]),
    current=st.integers(0, 1),
    autocontinue=st.integers(0, 1),
    param1=st.none() | st.floats(-1e6, 1e6),
    param2=st.none() | st.floats(width=32),
    param3=st.none() | st.floats(-1e3, 1e3),
    param4=st.none() | st.floats(-360, 360),
    x=st.floats(-90, 90),
    y=st.floats(-180, 180),
    z=st.floats(-1e4, 1e5, width=32),
    mission_type=st.sampled_from([0, 1, 2]),
)


@settings(max_examples=300, deadline=None)
@given(item=items, seq=st.integers(0, 255))
def test_prepacked_items_are_byte_equal_to_pymavlink_packing_to_wire(item, seq):
    wire = item.to_wire(3, 1)
    wire.mission_type = item.mission_type
    packed = pack_item(item, 3, 1, item.mission_type)
    assert packed.get_type() == "MISSION_ITEM_INT"
    ours, ref = Encoder(), _Frames(255, 190)
    ours._mav.seq = ref.mav.seq = seq
    assert ours.encode(packed) == ref.encode(wire)
    assert _fields(packed.to_message()) == _fields(wire)


def test_prepacked_items_are_signed_like_any_message():
    key = SigningKey.parse("c3" * 32)
    item = MissionItem(seq=4, command=16, x=43.5, y=1.4, z=30.0, param1=2.0)
    wire = item.to_wire(1, 1)
    a, b = Encoder(key=key, wall_time=1.7e9), Encoder(key=key, wall_time=1.7e9)
    frame = a.encode(pack_item(item, 1, 1, 0))
    assert frame == b.encode(wire) and frame[2] & mavlink.MAVLINK_IFLAG_SIGNED
    (msg,) = Decoder(key=key, wall_time=1.7e9).feed(frame, datagram=True)
    assert msg.get_type() == "MISSION_ITEM_INT" and msg.seq == 4
    assert Decoder(key=SigningKey.parse("d4" * 32), wall_time=1.7e9).feed(frame, datagram=True) == []


def test_items_that_do_not_fit_the_wire_are_refused():
    with pytest.raises(ValueError, match="does not fit"):
        pack_item(MissionItem(seq=0, command=16, param1=1e39), 1, 1, 0)
    with pytest.raises(ValueError):
        pack_item(MissionItem(seq=0, command=16, x=500.0, frame=0), 1, 1, 0)
    with pytest.raises(ValueError, match="does not fit"):
        pack_item(MissionItem(seq=70000, command=16), 1, 1, 0)
    assert struct.calcsize(_PLANS[mavlink.MAVLINK_MSG_ID_MISSION_ITEM_INT].unpacker.format) == 38
