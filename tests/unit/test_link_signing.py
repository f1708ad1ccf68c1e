"""MAVLink 2 signing as the spec says (https://mavlink.io/en/guide/message_signing.html), without sockets:
frames byte-equal to pymavlink's, timestamps from the clock, one stream table per GCS that refuses
replays and old frames whoever sends them, a forged frame that cannot lock the real sender out, and
errors that name signing as the reason a vehicle is not heard or does not answer."""

from __future__ import annotations

import asyncio

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from tests.link_frames import heartbeat
from vehicles.link import SignatureRejected, SigningKey, SigningState, UnsignedFrames
from vehicles.link.codec import Decoder, Encoder
from vehicles.link.link import Link
from vehicles.link.signing import NEW_STREAM_WINDOW, SIGNING_EPOCH, Rejection, timestamp_of
from vehicles.link.signing_report import signing_problem

KEY = SigningKey.parse("elaia unit test key")
T0 = 1.7e9  # a wall time in 2023


class Clock:
    """A wall clock the test moves."""

    def __init__(self, t: float = T0) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


def stamp(frame: bytes) -> int:
    return int.from_bytes(frame[-12:-6], "little")


def pymavlink_signed(msg, timestamp: int, sysid: int = 1, compid: int = 1) -> bytes:
    out: list[bytes] = []

    class W:
        def write(self, b):
            out.append(bytes(b))

    mav = mavlink.MAVLink(W(), srcSystem=sysid, srcComponent=compid)
    mav.signing.secret_key, mav.signing.sign_outgoing, mav.signing.timestamp = KEY.secret, True, timestamp
    mav.send(msg)
    return out[0]


def test_signed_frames_are_byte_equal_to_pymavlink_on_both_encoder_paths():
    clock = Clock()
    ts = timestamp_of(clock())
    for msg in (heartbeat(4), mavlink.MAVLink_statustext_message(4, b"PreArm: hello")):  # struct path, pymavlink
        enc = Encoder(sysid=1, compid=1, signing=SigningState(KEY, wall_clock=clock))
        assert enc.encode(msg) == pymavlink_signed(msg, ts)


def test_timestamps_follow_the_clock_and_never_repeat():
    clock = Clock()
    enc = Encoder(sysid=1, compid=1, signing=SigningState(KEY, wall_clock=clock))
    first = stamp(enc.encode(heartbeat()))
    assert first == int((T0 - SIGNING_EPOCH) * 100_000)  # 10 µs units since 2015-01-01 UTC
    burst = [stamp(enc.encode(heartbeat())) for _ in range(5)]  # faster than the clock ticks
    assert burst == list(range(first + 1, first + 6))
    clock.t += 90.0  # a link up for 90 s signs at the clock's time, not 90 s behind it
    assert stamp(enc.encode(heartbeat())) == first + 90 * 100_000
    clock.t -= 30.0  # a clock stepped back never makes a timestamp go back
    assert stamp(enc.encode(heartbeat())) == first + 90 * 100_000 + 1


def test_one_stream_table_refuses_replays_from_any_decoder_and_streams_older_than_a_minute():
    clock = Clock()
    vehicle = Encoder(sysid=1, compid=1, signing=SigningState(KEY, wall_clock=clock))
    old = vehicle.encode(heartbeat(1))
    new = vehicle.encode(heartbeat(2))
    gcs = SigningState(KEY, wall_clock=clock)
    a, b = Decoder(signing=gcs), Decoder(signing=gcs)  # two peers' decoders, one GCS
    assert [m.custom_mode for m in a.feed(new, datagram=True)] == [2]
    assert b.feed(new, datagram=True) == []  # the same frame again, from anywhere: a replay
    assert b.feed(old, datagram=True) == []  # older than the last of its stream
    assert gcs.rejections(1)[Rejection.REPLAY].frames == 2
    # A stream never seen is taken if it is at most a minute behind us, as the spec says
    late = SigningState(KEY, wall_clock=Clock(T0 + 59.0))
    assert len(Decoder(signing=late).feed(old, datagram=True)) == 1
    later = SigningState(KEY, wall_clock=Clock(T0 + 75.0))
    assert Decoder(signing=later).feed(old, datagram=True) == []
    assert later.rejections(1)[Rejection.TOO_OLD].frames == 1
    assert NEW_STREAM_WINDOW == 6_000_000


def test_a_forged_frame_with_a_future_timestamp_does_not_lock_the_real_stream_out():
    clock = Clock()
    gcs = SigningState(KEY, wall_clock=clock)
    decoder = Decoder(signing=gcs)
    forged = bytearray(
        Encoder(sysid=1, compid=1, signing=SigningState(KEY, wall_clock=Clock(T0 + 3600))).encode(heartbeat(9))
    )
    forged[-1] ^= 0xFF  # the signature no longer verifies; its timestamp is an hour ahead
    assert decoder.feed(bytes(forged), datagram=True) == []
    assert gcs.rejections(1)[Rejection.BAD_SIGNATURE].frames == 1 and gcs.streams() == 0
    real = Encoder(sysid=1, compid=1, signing=SigningState(KEY, wall_clock=clock))
    assert len(decoder.feed(real.encode(heartbeat(3)), datagram=True)) == 1  # pymavlink would refuse it


def test_unsigned_frames_are_refused_on_a_signed_link_and_counted_by_sysid():
    gcs = SigningState(KEY, wall_clock=Clock())
    decoder = Decoder(signing=gcs)
    assert decoder.feed(Encoder(sysid=3, compid=1).encode(heartbeat()), datagram=True, peer=("h", 1)) == []
    count = gcs.rejections(3)[Rejection.UNSIGNED]
    assert (count.frames, count.peer) == (1, ("h", 1))
    lenient = Decoder(signing=SigningState(KEY, allow_unsigned=True, wall_clock=Clock()))
    assert len(lenient.feed(Encoder(sysid=3, compid=1).encode(heartbeat()), datagram=True)) == 1


def bare_link(key: SigningKey | None) -> Link:
    clock = iter(range(10**9))
    return Link(
        lambda receiver: None,
        heartbeat_interval=None,
        signing_key=key,
        wall_clock=Clock(),
        clock=lambda: float(next(clock)) * 0.01,
    )


def test_a_wrong_key_is_named_not_a_missing_heartbeat():
    link = bare_link(KEY)
    other = Encoder(sysid=1, compid=1, signing=SigningState(SigningKey.parse("not the key"), wall_clock=Clock()))
    for _ in range(3):
        link._on_bytes(other.encode(heartbeat()), ("127.0.0.1", 5001))
    with pytest.raises(SignatureRejected) as info:
        asyncio.run(link.vehicles.wait(1, timeout=0.05))
    assert str(info.value).startswith(
        "signature rejected: 3 frame(s) of vehicle 1 from 127.0.0.1:5001 failed the MAVLink 2 signature check"
    )
    assert "signing key" in str(info.value)


def test_unsigned_vehicle_on_a_signed_link_and_signed_vehicle_on_a_keyless_link_are_named():
    link = bare_link(KEY)
    link._on_bytes(Encoder(sysid=2, compid=1).encode(heartbeat()), ("127.0.0.1", 5002))
    with pytest.raises(UnsignedFrames, match="unsigned frames from vehicle 2 on a signed link"):
        asyncio.run(link.vehicles.wait(2, timeout=0.05))
    keyless = bare_link(None)
    keyless._on_bytes(
        Encoder(sysid=4, compid=1, signing=SigningState(KEY, wall_clock=Clock())).encode(heartbeat()),
        ("127.0.0.1", 5004),
    )
    assert keyless.registry.get(4) is not None  # heard: a GCS without a key does not check
    problem = signing_problem(keyless.signing, 4)
    assert isinstance(problem, UnsignedFrames) and "signs its frames" in str(problem)
    assert "--signing-key" in str(problem) and "ELAIA_SIGNING_KEY" in str(problem)
    assert signing_problem(keyless.signing, 5) is None
