"""Each fault of the stub is observable on the wire by a plain pymavlink-codec GCS peer,
whether it comes from the API (`fleet.inject`) or from a scenario file."""

from __future__ import annotations

import math
import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_stub import (
    BatteryDrain,
    Duplication,
    LinkLoss,
    PacketLoss,
    PayloadFailure,
    Reboot,
    Slow,
    StubFleet,
    VehicleSpec,
    load_scenario,
)
from sitl_stub.peer import MavPeer
from tests.integration.test_stub_wire import LAT, LON, from_, items_for

pytestmark = [pytest.mark.slow, pytest.mark.timeout(90)]

M = mavlink


async def rover_fleet(gcs: MavPeer, speedup: float = 10.0, **kw) -> StubFleet:
    fleet = StubFleet(
        [VehicleSpec(kind="rover", sysid=3, lat=LAT, lon=LON, speed=4.0, services=("cam_eo", "marker"))],
        link=f"udpin://127.0.0.1:{gcs.port}",
        speedup=speedup,
        ready_after=0.0,
        **kw,
    )
    await fleet.start()
    await gcs.booted(3)
    gcs.ask(3, "GLOBAL_POSITION_INT", "SYS_STATUS")  # nothing but heartbeats comes unasked
    return fleet


async def drive(gcs: MavPeer, legs: list[tuple[float, float]]) -> None:
    assert await gcs.upload(3, items_for(3, legs, takeoff=False)) == M.MAV_MISSION_ACCEPTED
    gcs.command(3, M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    gcs.command(3, M.MAV_CMD_MISSION_START)


async def test_link_loss_silences_the_vehicle_both_ways_then_it_comes_back():
    async with await MavPeer.bind() as gcs:
        fleet = await rover_fleet(gcs)
        try:
            fleet.inject(3, LinkLoss(duration=20.0))  # 2 s of wall time at speedup 10
            t0 = time.monotonic()
            gcs.command(3, M.MAV_CMD_COMPONENT_ARM_DISARM, 1)  # lost: the vehicle hears nothing
            since = len(gcs.received)
            await gcs.recv("HEARTBEAT", from_(3, 1), since=since, timeout=20)
            gap = time.monotonic() - t0
            assert gap >= 1.5
            assert not fleet.state(3).armed and gcs.of("COMMAND_ACK") == []
        finally:
            await fleet.stop()


async def test_packet_loss_and_duplication_rates():
    async with await MavPeer.bind() as gcs:
        fleet = await rover_fleet(gcs, seed=7)
        try:
            fleet.inject(3, PacketLoss(rate=0.5))
            since = len(gcs.received)
            for _ in range(60):
                gcs.command(3, M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_HOME_POSITION)
            await fleet.wait_until(lambda f: f.stats["dropped_in"] + f.stats["received"] >= 60)
            await gcs.recv("HEARTBEAT", from_(3, 1))
            acks = len(gcs.of("COMMAND_ACK", since=since))
            assert 3 <= acks <= 35  # each ACK needs both ways: about a quarter get through
            fleet.inject(3, PacketLoss(rate=0.0))
            fleet.inject(3, Duplication(rate=1.0))
            since = len(gcs.received)
            for _ in range(3):
                await gcs.recv("HEARTBEAT", from_(3, 1))
            beats = gcs.of("HEARTBEAT", from_(3, 1), since=since)
            seqs = [m.get_seq() for m in beats]
            assert all(seqs.count(s) == 2 for s in set(seqs))  # every packet arrives twice
        finally:
            await fleet.stop()


async def test_slow_vehicle_moves_at_a_fraction_of_its_speed():
    async with await MavPeer.bind() as gcs:
        fleet = await rover_fleet(gcs)
        try:
            fleet.inject(3, Slow(factor=0.25))
            await drive(gcs, [(0.0, 500.0)])
            pos = await gcs.recv("GLOBAL_POSITION_INT", lambda m: from_(3)(m) and m.vx > 0)
            assert math.hypot(pos.vx, pos.vy) == pytest.approx(100, abs=2)  # 1 m/s in cm/s
        finally:
            await fleet.stop()


async def test_payload_failure_shows_in_component_heartbeats_and_failed_captures():
    async with await MavPeer.bind() as gcs:
        fleet = await rover_fleet(gcs)
        try:
            await gcs.recv("HEARTBEAT", lambda m: from_(3, 100)(m) and m.system_status == M.MAV_STATE_ACTIVE)
            fleet.inject(3, PayloadFailure(service="cam_eo", mode="critical"))
            await gcs.recv("HEARTBEAT", lambda m: from_(3, 100)(m) and m.system_status == M.MAV_STATE_CRITICAL)
            since = len(gcs.received)
            gcs.command(3, M.MAV_CMD_IMAGE_START_CAPTURE, 0, 0, 1, target_component=100)
            ack = await gcs.recv("COMMAND_ACK", from_(3, 100), since=since)
            cap = await gcs.recv("CAMERA_IMAGE_CAPTURED", from_(3, 100), since=since)
            assert ack.result == M.MAV_RESULT_FAILED and cap.capture_result == 0
            fleet.inject(3, PayloadFailure(service="marker", mode="silent"))
            await gcs.recv("HEARTBEAT", from_(3, 1))
            since = len(gcs.received)
            for _ in range(4):  # four autopilot heartbeats: ≥ 2 s simulated, no marker beat
                await gcs.recv("HEARTBEAT", from_(3, 1))
            assert gcs.of("HEARTBEAT", from_(3, 25), since=since) == []
            assert gcs.of("HEARTBEAT", from_(3, 100), since=since) != []
        finally:
            await fleet.stop()


async def test_battery_drain_falls_in_sys_status_and_triggers_failsafe_text():
    async with await MavPeer.bind() as gcs:
        fleet = await rover_fleet(gcs, speedup=20.0)
        try:
            first = await gcs.recv("SYS_STATUS", from_(3), since=0)
            fleet.inject(3, BatteryDrain(rate=5.0))
            await gcs.recv("SYS_STATUS", lambda m: from_(3)(m) and m.battery_remaining <= 50)
            assert first.battery_remaining == 100
            await gcs.recv("STATUSTEXT", lambda m: m.text == "Battery 1 is low", since=0)
        finally:
            await fleet.stop()


async def test_blocked_way_and_reboot_from_a_scenario_file(tmp_path):
    scenario = tmp_path / "faults.yaml"
    scenario.write_text(
        "faults:\n"
        "  - {at: 0, vehicle: 3, kind: blocked_way, seq: 2, short_m: 8}\n"
        "  - {at: 1000000, vehicle: all, kind: reboot}\n"
    )
    faults = load_scenario(scenario)
    assert [type(f.fault).__name__ for f in faults] == ["BlockedWay", "Reboot"]
    async with await MavPeer.bind() as gcs:
        fleet = await rover_fleet(gcs, faults=faults[:1])
        try:
            await drive(gcs, [(0.0, 20.0), (0.0, 60.0)])
            text = await gcs.recv("STATUSTEXT", lambda m: m.text.startswith("Way blocked"), since=0)
            assert "#2" in text.text and "8m short" in text.text
            assert [m.seq for m in gcs.of("MISSION_ITEM_REACHED")] == [1]
            before = (await gcs.recv("GLOBAL_POSITION_INT", from_(3))).time_boot_ms
            fleet.inject(3, Reboot(silent_s=1.0))
            since = len(gcs.received)
            await gcs.recv(
                "HEARTBEAT", lambda m: from_(3, 1)(m) and m.system_status != M.MAV_STATE_CALIBRATING, since=since
            )
            await fleet.wait_until(lambda f: f.state(3).ready)
            gcs.ask(3, "GLOBAL_POSITION_INT")  # a rebooted vehicle has forgotten what it was asked
            after = await gcs.recv("GLOBAL_POSITION_INT", from_(3))
            assert after.time_boot_ms < before
            since = len(gcs.received)
            gcs.send(M.MAVLink_mission_request_list_message(3, 1, 0))
            count = await gcs.recv("MISSION_COUNT", from_(3), since=since)
            assert count.count == 1  # the mission was lost: home only
            hb = await gcs.recv("HEARTBEAT", from_(3, 1))
            assert not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
        finally:
            await fleet.stop()
