"""Hostile peers over real UDP on 127.0.0.1, against stub vehicles (issue 13, points 4, 5 and 7):
impersonation of a vehicle and of the GCS, a flood of new source ports, and MAVLink 2 signing that
holds (replays from a new socket refused on both sides, a fleet up for longer than a minute, a wrong
or missing key named)."""

from __future__ import annotations

import asyncio
import contextlib
import socket
import time
from typing import Any

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_stub.fleet import StubFleet
from sitl_stub.transport import Encoder as StubEncoder
from sitl_stub.vehicle import VehicleSpec
from tests.conftest import until
from tests.harness import free_port
from tests.link_frames import heartbeat
from vehicles.items import MissionItem
from vehicles.link import ProtocolTimeouts, SignatureRejected, SigningKey, UnsignedFrames, open_link
from vehicles.link.codec import Decoder
from vehicles.link.signing import Rejection

pytestmark = pytest.mark.slow
LAT, LON = 43.565, 1.474
KEY = SigningKey.parse("elaia integration signing key")


def items(n: int, alt: float = 20.0) -> list[MissionItem]:
    home = MissionItem(seq=0, command=16, frame=0, x=LAT, y=LON, z=150.0)
    return [home, *(MissionItem(seq=i, command=16, x=LAT + i * 1e-5, y=LON, z=alt) for i in range(1, n))]


def copter(sysid: int = 1) -> VehicleSpec:
    return VehicleSpec(kind="copter", sysid=sysid, lat=LAT, lon=LON, alt=150.0)


def copter_fleet(url: str, *, sysid: int = 1, **options: Any) -> StubFleet:
    """One stub copter on `url`, booted and ready at once."""
    return StubFleet([copter(sysid)], link=url, ready_after=0.0, boot_time=0.0, **options)


class RawSocket:
    """A bare UDP socket on 127.0.0.1 (an attacker's, or a replayer's)."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.got: list[bytes] = []

    @property
    def address(self) -> tuple[str, int]:
        return self.sock.getsockname()

    def send(self, data: bytes, to: tuple[str, int]) -> None:
        with contextlib.suppress(BlockingIOError):
            self.sock.sendto(data, to)

    def drain(self) -> list[bytes]:
        while True:
            try:
                self.got.append(self.sock.recv(65536))
            except BlockingIOError:
                return self.got

    def close(self) -> None:
        self.sock.close()


# -- peer binding ------------------------------------------------------------------------------------------


async def test_an_impostor_vehicle_gets_no_reply_and_the_upload_reaches_the_real_vehicle():
    async with open_link("udpin://127.0.0.1:0", heartbeat_interval=0.2) as link:
        gcs = link.transport.local_address
        with copter_fleet(f"udpin://127.0.0.1:{gcs[1]}").run_in_thread() as fleet:
            await link.vehicles.wait(1, timeout=30)
            impostor, fake = RawSocket(), StubEncoder(1, 1)

            async def claim() -> None:  # heartbeats as sysid 1, fifty a second, from its own socket
                while True:
                    impostor.send(fake.encode(heartbeat(mode=6)), gcs)
                    await asyncio.sleep(0.02)

            task = asyncio.get_running_loop().create_task(claim())
            try:
                await until(lambda: link.peers.conflicts(), what="the impostor noticed")
                sent = link.frames_sent
                mission = items(12)
                await link.mission.upload(1, mission)
                await link.mission.verify(1, mission)
                await until(lambda: link.frames_sent >= sent + 40, what="the GCS sending")
            finally:
                task.cancel()
            assert len(fleet.state(1).mission) == 12  # the real vehicle holds it, not only home
            assert impostor.drain() == []  # not one reply, not one heartbeat went to the impostor
            (conflict,) = link.peers.conflicts()
            assert conflict.claimant == impostor.address and conflict.bound == link.peers.bound()[1]
            assert conflict.frames > 5 and link.registry.get(1).mode != "RTL"
            impostor.close()


@pytest.mark.parametrize("scheme", ["udpin", "udpout"])
async def test_frames_claiming_to_be_the_gcs_do_not_touch_the_stub_mission(scheme):
    gcs_port = free_port() if scheme == "udpin" else 0
    stub_url = f"udpin://127.0.0.1:{gcs_port}" if scheme == "udpin" else "udpout://127.0.0.1:0"
    with copter_fleet(stub_url).run_in_thread() as fleet:
        stub = fleet.address()
        gcs_url = f"udpin://127.0.0.1:{gcs_port}" if scheme == "udpin" else f"udpout://127.0.0.1:{stub[1]}"
        async with open_link(gcs_url) as link:  # heartbeats every second: the GCS stays bound
            await link.vehicles.wait(1, timeout=30)
            mission = items(8)
            await link.mission.upload(1, mission)
            await link.mission.verify(1, mission)
            endpoint = fleet._endpoints[fleet.link_of(1)]
            impostor, fake_gcs = RawSocket(), StubEncoder(255, 190)
            for _ in range(20):
                impostor.send(fake_gcs.encode(mavlink.MAVLink_mission_clear_all_message(1, 1, 0)), stub)
                impostor.send(fake_gcs.encode(mavlink.MAVLink_mission_count_message(1, 1, 0, 0)), stub)
            await until(lambda: endpoint.bindings.ignored >= 40, what="the stub ignoring the impostor")
            heard = link.registry.get(1).last_heartbeat
            await until(lambda: link.registry.get(1).last_heartbeat > heard + 1.0, what="two stub heartbeats")
            assert len(fleet.state(1).mission) == 8
            await link.mission.verify(1, mission)  # and the GCS still talks to it
            assert impostor.drain() == []  # the stub sends nothing to an address that claims the GCS
            impostor.close()


async def test_twenty_thousand_new_source_ports_leave_no_peer_and_raise_no_heartbeats():
    async with open_link("udpin://127.0.0.1:0", heartbeat_interval=0.2) as link:
        gcs = link.transport.local_address
        with copter_fleet(f"udpin://127.0.0.1:{gcs[1]}").run_in_thread() as fleet:
            await link.vehicles.wait(1, timeout=30)
            stub = fleet.address()
            spoof_vehicle, spoof_gcs = StubEncoder(1, 1), StubEncoder(255, 190)
            kept: list[RawSocket] = []
            for i in range(20_000):
                s = RawSocket()
                if i % 2:
                    s.send(spoof_vehicle.encode(heartbeat(6)), gcs)
                else:
                    s.send(b"\xfd\x10\x00\x00garbage from a new port", gcs)
                if i % 4 == 0:
                    s.send(spoof_gcs.encode(heartbeat(0)), stub)
                if i >= 20_000 - 20:
                    kept.append(s)  # the last 20 stay open, to see whether anything comes back
                else:
                    s.close()
                if i % 100 == 0:
                    await asyncio.sleep(0.001)  # let the link read, as it would under a real flood
            await until(
                lambda: link.peers.conflicts() and link.peers.conflicts()[0].frames > 100, what="the flood heard"
            )
            sent = link.frames_sent
            await until(lambda: link.frames_sent >= sent + 3, what="three more heartbeat rounds")
            assert link.peers.bound() == {1: link.peers.bound()[1]} and len(link.peers.conflicts()) == 1
            assert not hasattr(link, "_decoders") and link.transport.peers == ()
            endpoint = fleet._endpoints[fleet.link_of(1)]
            assert endpoint.bindings.addresses == (gcs,) and endpoint._parsers == {}
            assert all(s.drain() == [] for s in kept)
            for s in kept:
                s.close()


# -- signing -----------------------------------------------------------------------------------------------


class WallClock:
    """Wall seconds, moved by `offset` (a fleet or a link "up for" longer than the test has run)."""

    def __init__(self, offset: float = 0.0) -> None:
        self.offset = offset

    def __call__(self) -> float:
        return time.time() + self.offset


async def test_signed_vehicle_frames_replayed_from_a_new_socket_are_refused_by_the_gcs():
    clock = WallClock()
    async with open_link("udpin://127.0.0.1:0", signing_key=KEY, wall_clock=clock) as link:
        gcs = link.transport.local_address
        with copter_fleet(f"udpin://127.0.0.1:{gcs[1]}", signing_key=KEY.secret).run_in_thread():
            captured: list[bytes] = []
            async with contextlib.aclosing(link.events()) as events:
                async for ev in events:
                    if getattr(ev, "msg", None) is not None and ev.msg.get_type() == "HEARTBEAT":
                        captured.append(bytes(ev.msg.get_msgbuf()))
                        break
            assert captured[0][2] & mavlink.MAVLINK_IFLAG_SIGNED
            await link.command.set_mode(1, "GUIDED")
            replayer = RawSocket()
            for seconds_later in (20.0, 75.0):
                clock.offset = seconds_later  # as if the frame were replayed that much later
                before = link.signing.rejections(1).get(Rejection.REPLAY)
                count = before.frames if before else 0
                for _ in range(5):
                    replayer.send(captured[0], gcs)

                def refused(count: int = count) -> bool:
                    r = link.signing.rejections(1).get(Rejection.REPLAY)
                    return r is not None and r.frames >= count + 5

                await until(refused, what="the replays refused")
                assert link.registry.get(1).mode == "GUIDED"
            assert link.peers.conflicts() == ()  # refused by signing before any binding was asked
        # a GCS started afresh 75 s later: the captured frame's stream is new to it, and too old
        async with open_link("udpin://127.0.0.1:0", signing_key=KEY, wall_clock=WallClock(75.0)) as fresh:
            replayer.send(captured[0], fresh.transport.local_address)
            await until(lambda: fresh.signing.rejections(1), what="the replay seen")
            assert set(fresh.signing.rejections(1)) == {Rejection.TOO_OLD} and fresh.registry.get(1) is None
        replayer.close()


async def test_signed_gcs_frames_replayed_to_the_stub_from_a_new_socket_are_refused():
    stub_clock = WallClock()
    with StubFleet(
        [copter()],
        link="udpout://127.0.0.1:0",
        ready_after=0.0,
        boot_time=0.0,
        signing_key=KEY.secret,
        wall_clock=stub_clock,
    ).run_in_thread() as fleet:
        stub = fleet.address()
        # time passes for both sides (the GCS refuses a vehicle stamped more than a minute ahead of it)
        async with open_link(f"udpout://127.0.0.1:{stub[1]}", signing_key=KEY, wall_clock=stub_clock) as link:
            await link.vehicles.wait(1, timeout=30)
            frames: list[bytes] = []
            send = link.transport.send
            link.transport.send = lambda data, peer=None: (frames.append(data), send(data, peer))
            await link.mission.clear(1)  # captured on the wire: a signed MISSION_CLEAR_ALL
            link.transport.send = send
            clear = [f for f in frames if Decoder().feed(f, datagram=True)[0].get_type() == "MISSION_CLEAR_ALL"]
            mission = items(6)
            await link.mission.upload(1, mission)
            endpoint = fleet._endpoints[fleet.link_of(1)]
            replayer = RawSocket()
            for seconds_later in (20.0, 75.0):
                stub_clock.offset = seconds_later
                done = endpoint.refused.get("replay", 0)
                for f in clear:
                    replayer.send(f, stub)
                await until(
                    lambda done=done: endpoint.refused.get("replay", 0) >= done + len(clear), what="replays refused"
                )
                assert len(fleet.state(1).mission) == 6
            await link.mission.verify(1, mission)
            assert replayer.drain() == []
            replayer.close()


@pytest.mark.parametrize("aged", ["stub", "gcs"])
async def test_signed_upload_works_when_one_side_has_been_up_for_90_seconds(aged):
    """The spec's one-minute window for new streams: a side whose timestamps stopped at its start (they
    did) is refused by a peer it meets 90 s later. Time is moved, not waited for."""
    clock = WallClock(-90.0)  # the aged side starts "90 s ago"
    port = free_port()
    url = f"udpin://127.0.0.1:{port}"
    mission = items(5)
    if aged == "stub":
        fleet = copter_fleet(url, signing_key=KEY.secret, wall_clock=clock).run_in_thread()
        try:
            await until(lambda: fleet.stats["sent"] >= 2, what="the stub signing frames")
            clock.offset = 0.0  # 90 s later, the GCS comes up
            async with open_link(url, signing_key=KEY) as link:
                await link.vehicles.wait(1, timeout=30)
                await link.mission.upload(1, mission)
                await link.mission.verify(1, mission)
        finally:
            fleet.close()
        return
    async with open_link(url, signing_key=KEY, wall_clock=clock) as link:
        with copter_fleet(url, sysid=2, signing_key=KEY.secret, wall_clock=clock).run_in_thread():
            await link.vehicles.wait(2, timeout=30)
            await link.mission.upload(2, mission)  # the GCS signs "90 s ago", to a stub that shares that past
        clock.offset = 0.0  # 90 s later, a vehicle the GCS has never met
        with copter_fleet(url, sysid=1, signing_key=KEY.secret).run_in_thread() as fleet:
            await link.vehicles.wait(1, timeout=30)
            await link.mission.upload(1, mission)
            await link.mission.verify(1, mission)
            assert len(fleet.state(1).mission) == 5


async def test_a_wrong_key_a_missing_key_and_an_unsigned_vehicle_are_named():
    quick = ProtocolTimeouts(ack_timeout=0.3, retries=2)
    # the GCS and the vehicle hold different keys
    async with open_link("udpin://127.0.0.1:0", signing_key=SigningKey.parse("not the vehicle's")) as link:
        port = link.transport.local_address[1]
        with StubFleet(
            [copter()], link=f"udpin://127.0.0.1:{port}", ready_after=0.0, signing_key=KEY.secret
        ).run_in_thread():
            await until(lambda: link.signing.rejections(1), what="a refused frame")
            with pytest.raises(
                SignatureRejected,
                match=r"^signature rejected: \d+ frame\(s\) of vehicle 1 from "
                r"127\.0\.0\.1:\d+ failed the MAVLink 2 signature check",
            ):
                await link.vehicles.wait(1, timeout=0.5)
    # the vehicle signs, the GCS has no key: it hears the vehicle, the vehicle ignores it
    async with open_link("udpin://127.0.0.1:0", timeouts=quick) as link:
        port = link.transport.local_address[1]
        with copter_fleet(f"udpin://127.0.0.1:{port}", signing_key=KEY.secret).run_in_thread():
            await link.vehicles.wait(1, timeout=30)
            with pytest.raises(UnsignedFrames, match="unsigned frames to a signed vehicle: vehicle 1 signs") as info:
                await link.mission.upload(1, items(3))
            assert "no MISSION_REQUEST" in str(info.value) and "--signing-key" in str(info.value)
    # the GCS signs, the vehicle does not
    async with open_link("udpin://127.0.0.1:0", signing_key=KEY) as link:
        port = link.transport.local_address[1]
        with StubFleet([copter()], link=f"udpin://127.0.0.1:{port}", ready_after=0.0).run_in_thread():
            await until(lambda: link.signing.rejections(1), what="a refused frame")
            with pytest.raises(UnsignedFrames, match="unsigned frames from vehicle 1 on a signed link"):
                await link.vehicles.wait(1, timeout=0.5)


async def test_gcs_upload_fails_a_vehicle_another_address_claims_whoever_was_first(paper_on_port):
    """Before the first heartbeat nobody can tell the vehicle from an impostor: whichever is bound, the
    upload result names the conflict and is not a success (it used to print "verified yes")."""
    from gcs.fleetplan import prepare
    from gcs.upload import upload_fleet
    from missions import load_mission
    from missions.planner import PlannerConfig, plan

    path, port = paper_on_port
    mission = load_mission(path)
    fleet_plan = prepare(mission, plan(mission, PlannerConfig(workers=1, seed=0)))
    impostor, fake = RawSocket(), StubEncoder(1, 1)
    where = impostor.address

    async def claim() -> None:
        while True:
            impostor.send(fake.encode(heartbeat(mode=4)), ("127.0.0.1", port))
            await asyncio.sleep(0.02)

    task = asyncio.get_running_loop().create_task(claim())
    try:
        with StubFleet.from_mission_file(path, speedup=10).run_in_thread():
            results = await upload_fleet(
                mission,
                fleet_plan.items,
                wait=20,
                timeouts=ProtocolTimeouts(ack_timeout=0.4, item_timeout=0.15, retries=3),
            )
    finally:
        task.cancel()
        impostor.close()
    by_name = {r.vehicle: r for r in results}
    assert not by_name["a"].ok and "address conflict: vehicle 1: " in by_name["a"].error
    assert f"127.0.0.1:{where[1]}" in by_name["a"].error
    assert all(by_name[n].ok for n in ("b", "c", "d"))
