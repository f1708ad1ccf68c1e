"""Hostile input: random bytes, truncated frames, bad CRCs, unknown sysids and wrong target ids never
crash the link nor change what it knows about a vehicle."""

from __future__ import annotations

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from tests.link_frames import heartbeat as vehicle_heartbeat
from vehicles.items import MissionItem
from vehicles.link.codec import Decoder, Encoder
from vehicles.link.link import Link
from vehicles.link.mission import Upload
from vehicles.link.operations import _Running
from vehicles.link.protocol import Target

VEHICLE = Encoder(sysid=1, compid=1)


def heartbeat(mode: int = 4, enc: Encoder = VEHICLE) -> bytes:
    return enc.encode(vehicle_heartbeat(mode))


def position(lat: float, enc: Encoder = VEHICLE) -> bytes:
    return enc.encode(
        mavlink.MAVLink_global_position_int_message(0, int(lat * 1e7), 14740000, 150000, 20000, 0, 0, 0, 9000)
    )


def bare_link() -> Link:
    """A link that is never opened: its receive path runs without sockets or an event loop."""
    clock = iter(range(10**9))
    link = Link(lambda receiver: None, heartbeat_interval=None, clock=lambda: float(next(clock)))
    link._on_bytes(heartbeat(), "peer")
    link._on_bytes(position(43.5), "peer")
    return link


def known(link: Link):
    s = link.registry.get(1)
    return (s.mode, s.armed, s.kind, s.position.lat, s.compid, len(link.registry.vehicles()), link.peers.bound())


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(chunks=st.lists(st.binary(min_size=0, max_size=400), max_size=8), datagram=st.booleans())
def test_random_bytes_never_crash_nor_change_a_vehicle(chunks, datagram):
    link = bare_link()
    before = known(link)
    decoder = Decoder()
    for chunk in chunks:
        link._on_bytes(chunk, "peer")
        assert all(isinstance(m, mavlink.MAVLink_message) for m in decoder.feed(chunk, datagram=datagram))
    assert known(link) == before


@settings(max_examples=100, deadline=None)
@given(
    cut=st.integers(min_value=1, max_value=40),
    flip=st.integers(min_value=0, max_value=60),
    bit=st.integers(min_value=0, max_value=7),
)
def test_truncated_and_corrupted_frames_are_dropped_and_the_stream_recovers(cut, flip, bit):
    VEHICLE._mav.seq = 0  # the same bytes for the same example, run after run
    link = bare_link()
    before = known(link)
    frame = position(12.0)  # would move the vehicle if accepted
    link._on_bytes(frame[: min(cut, len(frame) - 1)], "peer")
    corrupt = bytearray(frame)
    corrupt[flip % len(corrupt)] ^= 1 << bit
    link._on_bytes(bytes(corrupt), "peer")
    assert known(link) == before
    # A stream parser may wait out a bogus length (up to one maximal frame, 280 bytes, maybe twice),
    # then it is in step again.
    for _ in range(40):
        link._on_bytes(heartbeat(mode=5), "peer")
    assert link.registry.get(1).mode == "LOITER"
    assert link.registry.get(1).position.lat == 43.5


def test_unknown_sysids_payload_components_and_wrong_targets_change_nothing():
    link = bare_link()
    before = known(link)
    stranger = Encoder(sysid=9, compid=1)
    link._on_bytes(position(10.0, stranger), "other")  # telemetry before any heartbeat from 9
    link._on_bytes(position(11.0, Encoder(sysid=1, compid=100)), "peer")  # a camera's position is not the vehicle's
    assert known(link)[:6] == before[:6]
    assert link.registry.get(9) is None
    # A reply addressed to another GCS must not drive our upload.
    op = Upload([MissionItem(seq=0, command=16), MissionItem(seq=1, command=16)], target=Target(system=1))
    link.operations._running.append(_Running(1, op, None, None))
    op.start(0.0)
    sent = []
    link.operations._send = lambda msg, sysid: sent.append(msg)  # what the operation sends
    for ts, tc in ((7, 190), (255, 42)):
        link._on_bytes(VEHICLE.encode(mavlink.MAVLink_mission_request_int_message(ts, tc, 0, 0)), "peer")
    assert sent == []
    link._on_bytes(VEHICLE.encode(mavlink.MAVLink_mission_request_int_message(255, 190, 0, 0)), "peer")
    assert [m.get_type() for m in sent] == ["MISSION_ITEM_INT"]
