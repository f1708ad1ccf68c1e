"""Peer binding on a udpin link, without sockets: a vehicle's address is learnt from its first heartbeat;
another address claiming its sysid is reported and ignored, and gets no reply; only a signed heartbeat
after the bound address went quiet, or the operator, moves the vehicle; nothing grows per address."""

from __future__ import annotations

from collections.abc import Hashable

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from tests.link_frames import heartbeat as vehicle_heartbeat
from vehicles.link import PeerConflict, PeerMoved, SigningKey, SigningState
from vehicles.link.codec import Decoder, Encoder
from vehicles.link.link import Link
from vehicles.link.peers import REBIND_QUIET

VEHICLE, IMPOSTOR = ("127.0.0.1", 40001), ("127.0.0.1", 40002)
KEY = SigningKey.parse("binding test key")


class FakeUdpin:
    """What the link needs of a udpin transport; keeps what was sent, to whom."""

    datagram = True
    single_peer = False
    closed = False

    def __init__(self) -> None:
        self.sent: list[tuple[bytes, Hashable]] = []

    def send(self, data: bytes, peer: Hashable | None = None) -> None:
        if peer is not None:
            self.sent.append((data, peer))

    def to(self, peer: Hashable) -> list:
        decoder = Decoder()
        return [m for data, p in self.sent if p == peer for m in decoder.feed(data, datagram=True)]


class Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def heartbeat(enc: Encoder, mode: int) -> bytes:
    return enc.encode(vehicle_heartbeat(mode))


def udpin_link(clock: Clock, key: SigningKey | None = None) -> tuple[Link, FakeUdpin]:
    link = Link(lambda receiver: None, heartbeat_interval=None, clock=clock, signing_key=key)
    transport = FakeUdpin()
    link.transport, link._datagram = transport, True
    return link, transport


def test_an_impostor_is_reported_ignored_and_never_answered():
    clock = Clock()
    link, transport = udpin_link(clock)
    events: list = []
    link.subscribers._queues.add(type("Q", (), {"maxsize": 0, "put_nowait": events.append, "qsize": lambda s: 0})())
    vehicle, impostor = Encoder(sysid=1, compid=1), Encoder(sysid=1, compid=1)
    link._on_bytes(heartbeat(vehicle, 4), VEHICLE)  # GUIDED
    for _ in range(50):
        link._on_bytes(heartbeat(impostor, 6), IMPOSTOR)  # RTL, if it were believed
    assert link.registry.get(1).mode == "GUIDED"
    assert link.peers.bound() == {1: VEHICLE}
    (conflict,) = link.peers.conflicts()
    assert (conflict.sysid, conflict.bound, conflict.claimant, conflict.frames) == (1, VEHICLE, IMPOSTOR, 50)
    assert "127.0.0.1:40002 claims its sysid" in conflict.describe() and "127.0.0.1:40001" in conflict.describe()
    assert [e for e in events if isinstance(e, PeerConflict)] == [
        PeerConflict(sysid=1, bound=VEHICLE, claimant=IMPOSTOR, time=conflict.time, frames=1)
    ]  # reported once
    link.send(mavlink.MAVLink_mission_count_message(1, 1, 3, 0), 1)
    link.send(mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS, 8, 0, 0, 4, 3))  # a broadcast
    assert transport.to(IMPOSTOR) == []
    # the vehicle got its telemetry requests when it appeared, then these two
    assert [m.get_type() for m in transport.to(VEHICLE)][-2:] == ["MISSION_COUNT", "HEARTBEAT"]


def test_unsigned_vehicle_on_a_new_port_waits_for_the_operator():
    clock = Clock()
    link, _ = udpin_link(clock)
    vehicle = Encoder(sysid=1, compid=1)
    link._on_bytes(heartbeat(vehicle, 4), VEHICLE)
    clock.t += 60.0  # rebooted: silent a minute, back on a new source port
    link._on_bytes(heartbeat(vehicle, 5), IMPOSTOR)
    assert link.peers.bound() == {1: VEHICLE} and link.registry.get(1).mode == "GUIDED"
    moved = link.peers.accept(1)
    assert isinstance(moved, PeerMoved) and (moved.old, moved.new) == (VEHICLE, IMPOSTOR)
    link._on_bytes(heartbeat(vehicle, 5), IMPOSTOR)
    assert link.registry.get(1).mode == "LOITER" and link.peers.conflicts() == ()
    link._on_bytes(heartbeat(vehicle, 4), VEHICLE)  # the old address is now the stranger
    assert link.registry.get(1).mode == "LOITER"


def test_signed_vehicle_moves_by_itself_only_once_its_old_address_is_quiet():
    clock = Clock()
    link, _ = udpin_link(clock, KEY)
    vehicle = Encoder(sysid=1, compid=1, signing=SigningState(KEY))
    link._on_bytes(heartbeat(vehicle, 4), VEHICLE)
    clock.t += REBIND_QUIET / 2
    link._on_bytes(heartbeat(vehicle, 5), IMPOSTOR)  # signed, but the vehicle is still talking: not moved
    assert link.peers.bound() == {1: VEHICLE}
    clock.t += REBIND_QUIET
    link._on_bytes(heartbeat(vehicle, 5), IMPOSTOR)
    assert link.peers.bound() == {1: IMPOSTOR} and link.registry.get(1).mode == "LOITER"


def test_twenty_thousand_new_source_ports_leave_no_table_behind(caplog):
    clock = Clock()
    link, transport = udpin_link(clock)
    link._on_bytes(heartbeat(Encoder(sysid=1, compid=1), 4), VEHICLE)
    spoof = Encoder(sysid=1, compid=1)
    strangers = [Encoder(sysid=s, compid=1) for s in range(2, 200)]
    for port in range(20_000):
        peer = ("127.0.0.1", 20_000 + port)
        data = (
            heartbeat(spoof, 6)
            if port % 3 == 0
            else (heartbeat(strangers[port % len(strangers)], 0) if port % 3 == 1 else b"\xfd\x09garbage")
        )
        link._on_bytes(data, peer)
    # strangers with their own sysids are vehicles too (first heartbeat): one address per sysid, no more
    assert len(link.peers.bound()) <= 1 + len(strangers) and link.peers.bound()[1] == VEHICLE
    assert len(link.peers._claims) <= 1 + len(strangers) and not hasattr(link, "_decoders")
    assert link.registry.get(1).mode == "GUIDED"
    (claim,) = [c for c in link.peers.conflicts() if c.sysid == 1]
    assert claim.addresses == 6667 and claim.frames == 6667
    # one warning per claimed sysid (the clock did not move): the flood does not flood the log
    assert len([r for r in caplog.records if r.levelname == "WARNING"]) == len(link.peers.conflicts())
    transport.sent.clear()
    link.send(mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS, 8, 0, 0, 4, 3))
    assert len(transport.sent) == len(set(link.peers.bound().values()))  # one heartbeat per vehicle address
