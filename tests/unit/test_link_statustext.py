"""STATUSTEXT reassembly under a flood (issue 24, finding 9): O(1) per chunk whatever waits for its next chunk,
and a bound on what one vehicle may leave waiting. Sans-IO: decoded messages and `now`."""

from __future__ import annotations

import time

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from vehicles.link.codec import Decoder, Encoder
from vehicles.link.registry import Registry

HEARTBEAT = mavlink.MAVLink_heartbeat_message(
    mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 0, 4, 3
)


def decoded(sysid: int, msgs: list) -> list:
    enc, dec = Encoder(sysid=sysid, compid=1), Decoder()
    return [m for msg in msgs for m in dec.feed(enc.encode(msg), datagram=True)]


def first_chunks(sysid: int, n: int, start: int = 1) -> list:
    """`n` texts' first chunks (50 characters: each waits for its next), ids from `start`."""
    texts = (mavlink.MAVLink_statustext_message(4, f"{i:<50}".encode(), start + i, 0) for i in range(n))
    return decoded(sysid, list(texts))


def registry_with(sysids: range) -> Registry:
    reg = Registry()
    for s in sysids:
        (hb,) = decoded(s, [HEARTBEAT])
        reg.receive(hb, 0.0)
    return reg


def test_a_flood_of_unfinished_texts_from_one_vehicle_leaves_a_bounded_few_waiting():
    reg = registry_with(range(1, 3))
    (other,) = first_chunks(2, 1, start=60000)
    reg.receive(other, 0.0)  # another vehicle's text, waiting for its end
    for msg in first_chunks(1, 20_000):
        reg.receive(msg, 0.5)  # all within the 2 s a text waits for its next chunk
    assert reg.texts_heard >= 20_000 - 16  # the oldest shown as they stand, not held
    assert [t.text for t in reg.texts() if t.sysid == 2] == []  # the other vehicle's still waits
    (end,) = decoded(2, [mavlink.MAVLink_statustext_message(4, b"end", 60000, 1)])
    reg.receive(end, 0.6)
    assert [t.text for t in reg.texts() if t.sysid == 2] == [f"{0:<50}end"]


def _seconds_for_texts(reg: Registry, msgs: list) -> float:
    best = float("inf")
    for _ in range(3):
        t = time.perf_counter()
        for m in msgs:
            reg.receive(m, 1.0)
        best = min(best, time.perf_counter() - t)
    return best


def test_a_text_costs_the_same_with_ten_or_four_thousand_texts_waiting():
    plain = decoded(1, [mavlink.MAVLink_statustext_message(6, f"t{i}".encode(), 0, 0) for i in range(2000)])
    few = registry_with(range(1, 2))
    for m in first_chunks(1, 10):
        few.receive(m, 0.0)
    many = registry_with(range(1, 251))
    for s in range(1, 251):
        for m in first_chunks(s, 16):
            many.receive(m, 0.0)
    assert many.texts_heard == 0  # all 4,000 wait
    # a scan of every waiting text per message made this 100 to 400 times slower; 8 is far above noise
    assert _seconds_for_texts(many, plain) < 8 * _seconds_for_texts(few, plain)
