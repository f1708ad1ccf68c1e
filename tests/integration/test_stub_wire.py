"""Stub vehicles over real sockets on 127.0.0.1, seen by a tiny pymavlink-codec GCS peer:
shared ports, routing, a mission flown in accelerated time, legacy requests, TCP, signing,
the mission-file loader, the threaded API and the command line."""

from __future__ import annotations

import asyncio
import os
import random
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_stub import Slow, StubFleet, VehicleSpec
from sitl_stub.kinematics import offset
from sitl_stub.peer import MavPeer
from sitl_stub.transport import Encoder, make_parser

pytestmark = [pytest.mark.slow, pytest.mark.timeout(90)]

M = mavlink
LAT, LON = 43.5650, 1.4740
REPO = Path(__file__).resolve().parents[2]
PAPER = REPO / "missions" / "examples" / "paper.yaml"


def items_for(
    target: int, legs: list[tuple[float, float]], alt: float = 20.0, takeoff: bool = True
) -> list[mavlink.MAVLink_message]:
    rel = M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    out = [M.MAVLink_mission_item_int_message(target, 1, 0, 0, 16, 1, 1, 0, 0, 0, 0, 0, 0, 0, 0)]
    if takeoff:
        out.append(M.MAVLink_mission_item_int_message(target, 1, len(out), rel, 22, 0, 1, 0, 0, 0, 0, 0, 0, alt, 0))
    for east, north in legs:
        lat, lon = offset(LAT, LON, east, north)
        out.append(
            M.MAVLink_mission_item_int_message(
                target, 1, len(out), rel, 16, 0, 1, 0, 0, 0, 0, round(lat * 1e7), round(lon * 1e7), alt, 0
            )
        )
    return out


def from_(sysid: int, compid: int | None = None):
    return lambda m: m.get_srcSystem() == sysid and (compid is None or m.get_srcComponent() == compid)


async def test_vehicles_share_one_gcs_port_with_distinct_sysids_and_are_routed_by_target():
    async with await MavPeer.bind() as gcs:
        specs = [
            VehicleSpec(kind="copter", sysid=1, lat=LAT, lon=LON, services=("cam_ir", "cam_eo")),
            VehicleSpec(kind="copter", sysid=2, lat=LAT, lon=LON),
            VehicleSpec(kind="rover", sysid=3, lat=LAT, lon=LON, services=("marker",)),
        ]
        async with StubFleet(specs, link=f"udpin://127.0.0.1:{gcs.port}", speedup=5.0, ready_after=0.0):
            for sysid in (1, 2, 3):
                await gcs.recv("HEARTBEAT", from_(sysid, 1), since=0)
            await gcs.recv("HEARTBEAT", from_(1, 100), since=0)
            await gcs.recv("HEARTBEAT", from_(1, 101), since=0)
            await gcs.recv("HEARTBEAT", from_(3, 25), since=0)
            kinds = {(m.get_srcSystem(), m.type) for m in gcs.of("HEARTBEAT", lambda m: m.get_srcComponent() == 1)}
            assert kinds == {(1, M.MAV_TYPE_QUADROTOR), (2, M.MAV_TYPE_QUADROTOR), (3, M.MAV_TYPE_GROUND_ROVER)}
            await gcs.booted(2)  # arming is refused while it boots
            since = len(gcs.received)
            gcs.command(2, M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            ack = await gcs.recv("COMMAND_ACK", since=since)
            assert ack.get_srcSystem() == 2 and ack.result == M.MAV_RESULT_ACCEPTED
            await gcs.recv("HEARTBEAT", lambda m: from_(2, 1)(m) and m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
            assert gcs.of("COMMAND_ACK", since=since) == [ack]  # only the target answered


async def test_copter_flies_a_mission_to_the_end_in_accelerated_time():
    async with await MavPeer.bind() as gcs:
        fleet = StubFleet(
            [VehicleSpec(kind="copter", sysid=1, lat=LAT, lon=LON, speed=10.0)],
            link=f"udpin://127.0.0.1:{gcs.port}",
            speedup=40.0,
            ready_after=2.0,
        )
        async with fleet:
            await gcs.booted(1)
            gcs.ask(1, "GLOBAL_POSITION_INT", "MISSION_CURRENT")  # ArduPilot sends them only when asked
            items = items_for(1, [(200.0, 0.0), (200.0, 200.0), (0.0, 200.0), (0.0, 0.0)])
            items.append(M.MAVLink_mission_item_int_message(1, 1, len(items), 3, 21, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0))
            assert await gcs.upload(1, items) == M.MAV_MISSION_ACCEPTED
            await fleet.wait_until(lambda f: f.state(1).ready)
            gcs.command(1, M.MAV_CMD_DO_SET_MODE, 1, 4)
            gcs.command(1, M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            t0 = time.monotonic()
            gcs.command(1, M.MAV_CMD_MISSION_START)
            land = len(items) - 1
            await gcs.recv("MISSION_ITEM_REACHED", lambda m: m.seq == land - 1, since=0, timeout=40.0)
            await gcs.recv("HEARTBEAT", lambda m: from_(1, 1)(m) and not m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
            wall = time.monotonic() - t0
            # landed, disarmed, no MISSION_ITEM_REACHED for the landing: the mission rewinds to 1
            reached = [m.seq for m in gcs.of("MISSION_ITEM_REACHED")]
            assert reached == list(range(1, land))
            since = len(gcs.received)
            done = await gcs.recv("MISSION_CURRENT", since=since)
            assert (done.seq, done.mission_state, done.total) == (
                1,
                M.MISSION_STATE_ACTIVE,
                land,
            )  # total excludes home
            # 800 m at 10 m/s plus climb and descent is ~110 s simulated: a few seconds of wall time
            assert wall < 20.0
            pos = gcs.of("GLOBAL_POSITION_INT", from_(1))[-1]
            assert abs(pos.lat - round(LAT * 1e7)) < 20 and pos.relative_alt < 100


async def test_ardupilot_legacy_option_requests_items_with_mission_request():
    async with await MavPeer.bind() as gcs:
        fleet = StubFleet(
            [VehicleSpec(kind="rover", sysid=5, lat=LAT, lon=LON)],
            link=f"udpin://127.0.0.1:{gcs.port}",
            ardupilot_legacy=True,
        )
        async with fleet:
            await gcs.booted(5)
            items = items_for(5, [(10.0, 0.0), (20.0, 0.0)], takeoff=False)
            assert await gcs.upload(5, items) == M.MAV_MISSION_ACCEPTED
            assert len(gcs.of("MISSION_REQUEST")) == 3 and gcs.of("MISSION_REQUEST_INT") == []
            assert len(fleet.state(5).mission) == 3


async def test_tcp_link_serves_mavlink_like_sitl_on_5760(caplog):
    fleet = StubFleet([VehicleSpec(kind="copter", sysid=9, lat=LAT, lon=LON)], link="tcp://127.0.0.1:0")
    async with fleet:
        host, port = fleet.address()
        reader, writer = await asyncio.open_connection(host, port)
        parser = make_parser(None)
        got = []
        deadline = time.monotonic() + 20
        while not any(m.get_type() == "HEARTBEAT" for m in got) and time.monotonic() < deadline:
            got += parser.parse_buffer(await asyncio.wait_for(reader.read(4096), 20)) or []
        assert any(m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 9 for m in got)
    # stopped with the client still connected: the connection ends, nothing is logged as an error
    await asyncio.wait_for(reader.read(), 10)  # EOF: the stub closed the connection
    writer.close()
    assert [r for r in caplog.records if r.levelname == "ERROR"] == []


async def test_signing_signs_everything_and_ignores_unsigned_or_wrongly_signed():
    key = bytes(range(32))
    async with (
        await MavPeer.bind(key=key) as good,
        await MavPeer.bind() as plain,
        await MavPeer.bind(key=bytes(32)) as wrong,
    ):
        fleets = [
            StubFleet(
                [VehicleSpec(kind="copter", sysid=1, lat=LAT, lon=LON)],
                link=f"udpin://127.0.0.1:{p.port}",
                signing_key=key.hex(),
                ready_after=0.0,
            )
            for p in (good, plain, wrong)
        ]
        for f in fleets:
            await f.start()
        try:
            for p in (good, plain):
                await p.booted(1)
            assert all(m._signed for m in good.received)
            await fleets[2].wait_until(lambda f: wrong.rejected > 0)
            assert wrong.received == []  # the wrong key verifies nothing
            beats, refused = len(plain.of("HEARTBEAT")), wrong.rejected
            for p in (plain, wrong):
                p.command(1, M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            good.command(1, M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            ack = await good.recv("COMMAND_ACK", since=0)
            assert ack.result == M.MAV_RESULT_ACCEPTED and fleets[0].state(1).armed
            # The others' vehicles have sent two more frames since the command reached them: an answer,
            # had there been one, would have come before them (one socket, in order)
            await fleets[1].wait_until(lambda f: len(plain.of("HEARTBEAT")) >= beats + 2)
            await fleets[2].wait_until(lambda f: wrong.rejected >= refused + 2)
            assert plain.of("COMMAND_ACK") == [] and not fleets[1].state(1).armed
            assert not fleets[2].state(1).armed
        finally:
            for f in fleets:
                await f.stop()


async def test_mission_file_vehicles_start_at_their_points_on_their_links():
    async with await MavPeer.bind() as gcs:
        fleet = StubFleet.from_mission_file(PAPER, link=f"udpin://127.0.0.1:{gcs.port}", speedup=10.0)
        async with fleet:
            for sysid in (1, 2, 3, 4):
                await gcs.recv("HEARTBEAT", from_(sysid, 1), since=0)
                gcs.ask(sysid, "GLOBAL_POSITION_INT")
            for sysid in (1, 2, 3, 4):
                await gcs.recv("GLOBAL_POSITION_INT", from_(sysid, 1), since=0)
            pos = {m.get_srcSystem(): m for m in gcs.of("GLOBAL_POSITION_INT")}
            assert pos[1].lat == round(43.5650 * 1e7) and pos[1].lon == round(1.4740 * 1e7)
            states = fleet.states()
            assert {s.name for s in states.values()} == {"a", "b", "c", "d"}
            assert states[3].kind == "rover" and states[3].payload_modes == {"marker": "ok", "theodolite": "ok"}


def test_run_in_thread_for_synchronous_callers():
    before = threading.active_count()
    fleet = StubFleet(
        [VehicleSpec(kind="rover", sysid=4, lat=LAT, lon=LON)],
        link="udpout://127.0.0.1:0",
        speedup=10.0,
        ready_after=0.0,
        boot_time=0.0,
    )
    with fleet.run_in_thread():  # `with fleet:` alone starts it as well
        assert threading.active_count() == before + 1
        host, port = fleet.address()
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sock.bind(("127.0.0.1", 0))
        sock.settimeout(1.0)
        enc = Encoder(255, 190)
        sock.sendto(enc.encode(M.MAVLink_command_long_message(4, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)), (host, port))
        parser, got, deadline = make_parser(None), [], time.monotonic() + 20
        while not any(m.get_type() == "COMMAND_ACK" for m in got) and time.monotonic() < deadline:
            try:
                got += parser.parse_buffer(sock.recv(65536)) or []
            except TimeoutError:
                continue
        sock.close()
        assert any(m.get_type() == "COMMAND_ACK" and m.result == 0 for m in got)
        assert fleet.state(4).armed
        fleet.inject(4, Slow(factor=0.5))
        assert fleet.vehicles[4].faults.speed_factor == 0.5
    assert fleet._thread is None and threading.active_count() == before


async def test_command_line_runs_vehicles_and_stops_cleanly_on_ctrl_c(tmp_path):
    async with await MavPeer.bind() as gcs:
        env = {**os.environ, "PYTHONPATH": str(REPO)}
        proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "sitl_stub",
                "--vehicle",
                "copter:7",
                "--vehicle",
                "rover:8:cam_eo",
                "--link",
                f"udpin://127.0.0.1:{gcs.port}",
                "--speedup",
                "5",
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
            cwd=tmp_path,
        )
        try:
            await gcs.recv("HEARTBEAT", from_(7, 1), since=0, timeout=30)
            await gcs.recv("HEARTBEAT", from_(8, 100), since=0, timeout=30)
        finally:
            proc.send_signal(signal.SIGINT)
            out, err = proc.communicate(timeout=20)
        assert proc.returncode == 0, err
        assert "copter sysid 7" in out and "stopped" in out and "Traceback" not in err


def test_command_line_rejects_bad_input_with_a_message(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("origin: {lat: 1, lon: 2}\nvehicles: {x: {kind: boat, sysid: 1, link: 'udpin://127.0.0.1:1'}}\n")
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    for args in (
        [str(bad)],
        ["--vehicle", "copter:1", "--link", "serial:///dev/x"],
        ["--vehicle", "copter:1", "--link", "udpin://127.0.0.1:9", "--signing-key", "secret-not-hex"],
        [str(tmp_path / "missing.yaml")],
    ):
        r = subprocess.run(
            [sys.executable, "-m", "sitl_stub", *args], capture_output=True, text=True, env=env, timeout=30
        )
        assert r.returncode == 2 and r.stderr.startswith("sitl-stub: error:") and "Traceback" not in r.stderr
        assert "secret-not-hex" not in r.stderr + r.stdout  # a key is never echoed
    assert (
        "vehicles.x.kind"
        in subprocess.run([sys.executable, "-m", "sitl_stub", str(bad)], capture_output=True, text=True, env=env).stderr
    )


async def test_garbage_and_broken_packets_are_counted_and_the_vehicle_carries_on():
    rng = random.Random(3)
    async with await MavPeer.bind() as gcs:
        fleet = StubFleet(
            [VehicleSpec(kind="copter", sysid=1, lat=LAT, lon=LON)],
            link=f"udpin://127.0.0.1:{gcs.port}",
            ready_after=0.0,
        )
        async with fleet:
            await gcs.booted(1)
            good = Encoder(255, 190).encode(M.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
            broken = bytearray(good)
            broken[-1] ^= 0xFF  # bad CRC
            junk = [bytes(rng.randrange(256) for _ in range(rng.randrange(1, 300))) for _ in range(50)]
            for data in [*junk, bytes(broken), good[:7], b"\xfd" * 40]:
                gcs._transport.sendto(data, gcs.remote)
            ep = fleet._endpoints[fleet.link_of(1)]
            await fleet.wait_until(lambda f: ep.rejected >= 1)
            since = len(gcs.received)
            gcs.command(1, M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            ack = await gcs.recv("COMMAND_ACK", since=since)
            assert ack.result == M.MAV_RESULT_ACCEPTED and fleet.state(1).armed


async def test_one_fleet_on_several_links_keeps_each_vehicle_on_its_own():
    async with await MavPeer.bind() as gcs_a, await MavPeer.bind() as gcs_b:
        specs = [
            VehicleSpec(kind="copter", sysid=1, lat=LAT, lon=LON, link=f"udpin://127.0.0.1:{gcs_a.port}"),
            VehicleSpec(kind="rover", sysid=2, lat=LAT, lon=LON, link=f"udpin://127.0.0.1:{gcs_b.port}"),
        ]
        async with StubFleet(specs, speedup=5.0):
            await gcs_a.recv("HEARTBEAT", from_(1, 1), since=0)
            await gcs_b.recv("HEARTBEAT", from_(2, 1), since=0)
            assert {m.get_srcSystem() for m in gcs_a.received} == {1}
            assert {m.get_srcSystem() for m in gcs_b.received} == {2}


async def test_a_vehicle_obeys_only_its_gcs_sysid_from_another_address_too():
    # Issue 24: a socket posing as sysid 254 (only 255, the GCS, is bound) disarmed flying copters. ArduPilot
    # with MAV_OPTIONS bit 0 drops any sysid but MAV_GCS_SYSID's without a word; the stub does so by default.
    fleet = StubFleet(
        [VehicleSpec(kind="copter", sysid=1, lat=LAT, lon=LON)],
        link="udpout://127.0.0.1:0",
        speedup=5.0,
        ready_after=0.0,
        boot_time=0.0,
    )
    async with fleet:
        host, port = fleet.address()
        async with await MavPeer.connect(host, port) as gcs, await MavPeer.connect(host, port, sysid=254) as spoof:
            gcs.heartbeat()
            await gcs.booted(1)
            for command, *p in ((M.MAV_CMD_DO_SET_MODE, 1, 4), (M.MAV_CMD_COMPONENT_ARM_DISARM, 1)):
                since = len(gcs.received)
                gcs.command(1, command, *p)
                assert (await gcs.recv("COMMAND_ACK", since=since)).result == M.MAV_RESULT_ACCEPTED
            gcs.command(1, M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 20)
            await fleet.wait_until(lambda f: f.state(1).position.alt > 5.0, timeout=20)
            spoof.heartbeat()
            await spoof.recv("HEARTBEAT", from_(1, 1), since=0)  # it hears the vehicle: its address is bound
            spoof.command(1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196)  # forced disarm in flight
            spoof.command(1, M.MAV_CMD_DO_SET_MODE, 1, 9)  # LAND
            spoof.send(M.MAVLink_set_mode_message(1, 1, 6))  # RTL
            spoof.send(M.MAVLink_mission_clear_all_message(1, 1, 0))
            spoof.send(M.MAVLink_param_set_message(1, 1, b"WPNAV_SPEED", 100.0, M.MAV_PARAM_TYPE_REAL32))
            since = len(gcs.received)
            gcs.command(1, M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_HEARTBEAT)
            # one socket, one queue: once the GCS's later frame is answered, the spoofer's have been handled
            await gcs.recv("COMMAND_ACK", lambda m: m.command == M.MAV_CMD_REQUEST_MESSAGE, since=since)
            st = fleet.state(1)
            assert st.armed and st.mode_name == "GUIDED" and st.position.alt > 5.0 and st.speed == 10.0
            # what it hears is what the GCS's link carries (a shared link): nothing answers the spoofer
            assert not spoof.of("COMMAND_ACK", lambda m: m.target_system == 254)
            assert not spoof.of("PARAM_VALUE") and not spoof.of("MISSION_ACK")
            assert fleet.vehicles[1].gcs.ignored == {254: 6}


async def test_gcs_sysids_none_obeys_any_sysid_as_ardupilot_does_out_of_the_box():
    fleet = StubFleet(
        [VehicleSpec(kind="rover", sysid=2, lat=LAT, lon=LON)],
        link="udpout://127.0.0.1:0",
        ready_after=0.0,
        boot_time=0.0,
        gcs_sysids=None,
    )
    async with fleet, await MavPeer.connect(*fleet.address(), sysid=254) as other:
        other.heartbeat()
        await other.booted(2)
        other.command(2, M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        assert (await other.recv("COMMAND_ACK", since=0)).result == M.MAV_RESULT_ACCEPTED
        assert fleet.state(2).armed
