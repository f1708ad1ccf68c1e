"""Pair tests: the GCS protocol operations against the stub's own ArduPilot vehicle (`sitl_stub`, the
same MissionServer and command handling `gcs demo` flies), over a fake link that drops, duplicates and
reorders frames (virtual time, seeded, no sockets)."""

from __future__ import annotations

import asyncio
import contextlib
import heapq
import itertools
import random

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_stub import faults as F
from sitl_stub import mission_protocol
from sitl_stub.vehicle import SUB_STEP_S, SimVehicle, VehicleSpec
from vehicles.firmware import ARDUPILOT, holds
from vehicles.items import MissionItem, equal_on_wire
from vehicles.link import (
    CommandRejected,
    Link,
    MissionRejected,
    OperationEvent,
    Received,
    TransferStats,
    TransferTimeout,
    VehicleNotFound,
)
from vehicles.link import commands as cmd
from vehicles.link import mission as proto
from vehicles.link.codec import Decoder, Encoder
from vehicles.link.protocol import Done, Failed, Progress, ProtocolTimeouts, Target
from vehicles.link.transport import LinkURL, Transport

TARGET = Target(system=1, component=1)
HOME = (43.565, 1.474, 150.0)


def make_items(n: int, *, mission_type: int = 0) -> list[MissionItem]:
    items = [
        MissionItem(
            seq=0,
            command=mavlink.MAV_CMD_NAV_WAYPOINT,
            frame=mavlink.MAV_FRAME_GLOBAL,
            x=HOME[0],
            y=HOME[1],
            z=HOME[2],
            mission_type=mission_type,
        )
    ]
    for i in range(1, n):
        items.append(
            MissionItem(
                seq=i,
                command=mavlink.MAV_CMD_NAV_WAYPOINT,
                x=43.565 + i * 1.234567e-5,
                y=1.474 - i * 7.654321e-6,
                z=20.0 + i * 0.5,
                param1=float(i % 3),
                param4=None if i % 2 else 90.0,
                mission_type=mission_type,
            )
        )
    return items


class StubPeer:
    """The stub's own vehicle (`sitl_stub.SimVehicle`: its MissionServer, commands, telemetry, all as
    ArduPilot 4.7 does them) in the pair's virtual time. What the tests need beyond it is a wire filter:
    `alive` False silences it; `set_current_command` False answers DO_SET_MISSION_CURRENT as a firmware
    without the command does; `refuse_arm_until` refuses arming (the stub's ArmRefused fault) until then."""

    def __init__(
        self,
        sysid: int = 1,
        *,
        kind: str = "copter",
        legacy_requests: bool = False,
        set_current_command: bool = True,
        refuse_arm_until: float | None = None,
        deny_uploads: bool = False,
    ) -> None:
        spec = VehicleSpec(kind=kind, sysid=sysid, lat=HOME[0] + 1e-4, lon=HOME[1], alt=HOME[2] - 3)
        self.sim = SimVehicle(spec, legacy_requests=legacy_requests, ready_after=0.0, boot_time=0.0)
        self.sysid = sysid
        self.alive = True
        self.set_current_command = set_current_command
        self.refuse_arm_until = refuse_arm_until
        if refuse_arm_until is not None:
            self.sim.apply(F.ArmRefused())
        if deny_uploads:
            self.sim.apply(F.MissionDenied())
        self.sim.advance(SUB_STEP_S, 0.0)  # the position estimate is ready: home is set
        self.clock = 0.0  # the pair's virtual time, which only goes on

    def stored(self, mission_type: int = 0) -> list[MissionItem]:
        """The list as the vehicle keeps it (a mission's item 0 is its home)."""
        return [MissionItem.from_wire(it.to_message(255, 190)) for it in self.sim.protocol.items(mission_type)]

    @property
    def armed(self) -> bool:
        return self.sim.armed

    def receive(self, msg, now: float) -> list:
        if not self.alive or getattr(msg, "target_system", self.sysid) not in (0, self.sysid):
            return []
        if (
            not self.set_current_command
            and msg.get_type() == "COMMAND_LONG"
            and msg.command == mavlink.MAV_CMD_DO_SET_MISSION_CURRENT
        ):
            return [mavlink.MAVLink_command_ack_message(msg.command, mavlink.MAV_RESULT_UNSUPPORTED)]
        return [m for _, m in self.sim.handle(msg, now)]

    def tick(self, now: float) -> list:
        if self.refuse_arm_until is not None and now >= self.refuse_arm_until:
            self.refuse_arm_until = None
            self.sim.apply(F.ArmRefused(reason=""))
        out = [m for _, m in self.sim.advance(now - self.clock, now)]
        self.clock = now
        return out if self.alive else []


class LossyNet:
    """Frames in flight with random delay (so reordering), loss and duplication, in virtual time."""

    def __init__(self, seed: int, *, loss: float = 0.0, dup: float = 0.0, max_delay: float = 0.0) -> None:
        self.rng = random.Random(seed)
        self.loss, self.dup, self.max_delay = loss, dup, max_delay
        self._queue: list = []
        self._order = itertools.count()
        self.sent = self.dropped = 0

    def push(self, frame: bytes, now: float, to: str) -> None:
        self.sent += 1
        copies = 2 if self.rng.random() < self.dup else 1
        for _ in range(copies):
            if self.rng.random() < self.loss:
                self.dropped += 1
                continue
            at = now + 0.001 + self.rng.random() * self.max_delay
            heapq.heappush(self._queue, (at, next(self._order), to, frame))

    def due(self, now: float):
        while self._queue and self._queue[0][0] <= now:
            _, _, to, frame = heapq.heappop(self._queue)
            yield to, frame


def run_pair(op, vehicle: StubPeer, net: LossyNet, *, limit: float = 120.0, dt: float = 0.005):
    """Drive one GCS operation against the vehicle until it finishes; returns (events, seconds it took)."""
    gcs_enc, gcs_dec = Encoder(), Decoder()
    veh_enc, veh_dec = Encoder(sysid=vehicle.sysid, compid=1), Decoder()
    events: list = []
    now = start = vehicle.clock

    def out(step):
        for m in step.send:
            net.push(gcs_enc.encode(m), now, "vehicle")
        events.extend(step.events)

    out(op.start(now))
    while not op.end.finished and now < start + limit:
        now += dt
        for to, frame in list(net.due(now)):
            if to == "vehicle":
                for msg in veh_dec.feed(frame):
                    for reply in vehicle.receive(msg, now):
                        net.push(veh_enc.encode(reply), now, "gcs")
            else:
                for msg in gcs_dec.feed(frame):
                    if getattr(msg, "target_system", 0) in (0, 255):
                        out(op.receive(msg, now))
        for reply in vehicle.tick(now):
            net.push(veh_enc.encode(reply), now, "gcs")
        out(op.tick(now))
    return events, now - start


def outcome(events):
    final = [e for e in events if isinstance(e, Done | Failed)]
    assert len(final) == 1, events
    return final[0]


def run_ok(op, vehicle: StubPeer, seed: int, **net):
    """Run `op` and require it to succeed; its value."""
    done = outcome(run_pair(op, vehicle, LossyNet(seed, **net))[0])
    assert isinstance(done, Done), done
    return done.value


LOSSY = {"loss": 0.2, "dup": 0.1, "max_delay": 0.03}


def fence_square(n: int = 4) -> list[MissionItem]:
    """An inclusion polygon of `n` vertices around HOME, as the fence mission type carries it."""
    corners = [(HOME[0] + dx, HOME[1] + dy) for dx, dy in ((-1e-3, -1e-3), (-1e-3, 1e-3), (1e-3, 1e-3), (1e-3, -1e-3))]
    return [
        MissionItem(
            seq=i,
            command=mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
            frame=mavlink.MAV_FRAME_GLOBAL,
            param1=float(n),
            x=lat,
            y=lon,
            mission_type=mavlink.MAV_MISSION_TYPE_FENCE,
        )
        for i, (lat, lon) in enumerate(corners[:n])
    ]


# -- upload / download -----------------------------------------------------------------------------


def test_upload_then_download_on_a_perfect_link_is_exact_and_quick():
    vehicle, items = StubPeer(), make_items(100)
    events, t = run_pair(proto.Upload(items, target=TARGET, firmware=ARDUPILOT), vehicle, LossyNet(1))
    done = outcome(events)
    assert isinstance(done, Done) and done.value.items == 100 and done.value.resent == 0
    assert t < 1.5  # 100 round trips of 1-2 ms each, no waiting on timers
    assert [p.done for p in events if isinstance(p, Progress)] == list(range(1, 101))
    assert holds(ARDUPILOT, items, vehicle.stored())
    got = run_ok(proto.Download(target=TARGET), vehicle, 2)
    assert len(got) == 100
    assert not equal_on_wire(got[0], items[0])  # the vehicle put its home at item 0
    assert holds(ARDUPILOT, items, got)


@pytest.mark.parametrize("seed", range(16))
def test_upload_and_verify_complete_under_20_percent_loss_duplicates_and_reordering(seed):
    # ArduPilot's own habits under loss: a wrong item gets INVALID_SEQUENCE, a missing one is asked again
    # after 1 s, an upload silent for 8 s is cancelled; half the vehicles ask with legacy MISSION_REQUEST
    vehicle, items, net = StubPeer(legacy_requests=seed % 2 == 0), make_items(40), LossyNet(seed, **LOSSY)
    events, _ = run_pair(proto.Upload(items, target=TARGET, firmware=ARDUPILOT), vehicle, net)
    assert isinstance(outcome(events), Done), outcome(events)
    assert net.dropped > 0
    assert holds(ARDUPILOT, items, vehicle.stored())
    got = run_ok(proto.Download(target=TARGET), vehicle, seed + 100, **LOSSY)
    assert len(got) == len(items)
    assert holds(ARDUPILOT, items, got)


def test_a_lost_final_ack_is_settled_by_reading_back_and_a_read_back_of_other_items_fails():
    vehicle, items = StubPeer(), make_items(8)
    orig = vehicle.receive

    def lose_final_ack(msg, now):
        out = orig(msg, now)
        if msg.get_type() == "MISSION_ITEM_INT" and msg.seq == 7:
            return [m for m in out if m.get_type() != "MISSION_ACK"]
        return out

    vehicle.receive = lose_final_ack
    done = run_ok(proto.Upload(items, target=TARGET, firmware=ARDUPILOT), vehicle, 30)
    assert done.confirmed_by_download
    assert 2.9 < done.seconds < 3.5  # two ack timeouts, then a quick read-back
    # ...and a read-back that shows another item than the one sent is a failure, not a success
    vehicle2 = StubPeer()
    orig2 = vehicle2.receive

    def lose_and_garble(msg, now):
        if msg.get_type() == "MISSION_ITEM_INT" and msg.seq == 7:
            msg.z += 10.0  # what the vehicle keeps is not what was sent
            return [m for m in orig2(msg, now) if m.get_type() != "MISSION_ACK"]
        return orig2(msg, now)

    vehicle2.receive = lose_and_garble
    failed = outcome(run_pair(proto.Upload(items, target=TARGET, firmware=ARDUPILOT), vehicle2, LossyNet(31))[0])
    assert isinstance(failed, Failed) and "read back is not the one sent" in failed.message


def test_a_lost_last_item_found_while_reading_back_is_sent_again(monkeypatch):
    monkeypatch.setattr(mission_protocol, "RETRY_S", 60.0)  # the vehicle never asks again by itself
    vehicle, items = StubPeer(), make_items(6)
    orig, dropped = vehicle.receive, []

    def lose_last_item_twice(msg, now):
        if msg.get_type() == "MISSION_ITEM_INT" and msg.seq == 5 and len(dropped) < 2:
            dropped.append(now)
            return []
        return orig(msg, now)

    vehicle.receive = lose_last_item_twice
    done = run_ok(proto.Upload(items, target=TARGET, firmware=ARDUPILOT), vehicle, 32)
    assert not done.confirmed_by_download  # the real ACK came in the end
    assert len(dropped) == 2 and len(vehicle.stored()) == 6


def test_upload_to_a_vehicle_that_vanishes_mid_transfer_times_out_with_where_it_stopped():
    vehicle, items = StubPeer(), make_items(50)
    op = proto.Upload(items, target=TARGET, firmware=ARDUPILOT)
    orig = vehicle.receive

    def dying(msg, now):
        if msg.get_type() == "MISSION_ITEM_INT" and msg.seq == 20:
            vehicle.alive = False
        return orig(msg, now)

    vehicle.receive = dying
    events, t = run_pair(op, vehicle, LossyNet(3))
    failed = outcome(events)
    assert isinstance(failed, Failed) and failed.kind == "timeout"
    assert "after item 20 of 50" in failed.message
    assert 7.0 < t < 9.0  # 30 re-sends 250 ms apart (5 ack timeouts' worth), not minutes


def test_upload_rejected_by_the_vehicle_names_the_mav_mission_result():
    # ArduPilot 4.7 SITL keeps at most 650 mission items (measured) and says so at MISSION_COUNT
    failed = outcome(
        run_pair(proto.Upload(make_items(651), target=TARGET, firmware=ARDUPILOT), StubPeer(), LossyNet(4))[0]
    )
    assert isinstance(failed, Failed) and failed.kind == "rejected" and failed.result == "MAV_MISSION_NO_SPACE"
    denied = StubPeer(deny_uploads=True)
    failed = outcome(run_pair(proto.Upload(make_items(5), target=TARGET), denied, LossyNet(4))[0])
    assert failed.kind == "rejected" and failed.result == "MAV_MISSION_DENIED"


def test_vehicle_that_never_answers_count_times_out_after_the_spec_retries():
    vehicle = StubPeer()
    vehicle.alive = False
    timeouts = ProtocolTimeouts(ack_timeout=0.1, retries=3)
    events, t = run_pair(proto.Upload(make_items(3), target=TARGET, timeouts=timeouts), vehicle, LossyNet(5))
    failed = outcome(events)
    assert failed.kind == "timeout" and "no MISSION_REQUEST after MISSION_COUNT" in failed.message
    assert 0.39 < t < 0.5  # 1 try + 3 retries of 100 ms


def test_empty_upload_and_clear_and_fence_mission_type_stay_separate():
    vehicle = StubPeer()
    fence = mavlink.MAV_MISSION_TYPE_FENCE
    run_ok(proto.Upload(make_items(6), target=TARGET, firmware=ARDUPILOT), vehicle, 6)
    run_ok(proto.Upload(fence_square(), target=TARGET, firmware=ARDUPILOT, mission_type=fence), vehicle, 7)
    assert len(vehicle.stored(0)) == 6 and len(vehicle.stored(fence)) == 4
    run_ok(proto.Clear(target=TARGET), vehicle, 8)
    assert vehicle.stored(0) == [] and len(vehicle.stored(fence)) == 4
    assert run_ok(proto.Download(target=TARGET), vehicle, 9) == ()
    run_ok(proto.Upload([], target=TARGET, firmware=ARDUPILOT), vehicle, 10)
    assert len(run_ok(proto.Download(target=TARGET, mission_type=fence), vehicle, 11)) == 4


def test_partial_write_replaces_only_its_range():
    vehicle, items = StubPeer(), make_items(10)
    run_ok(proto.Upload(items, target=TARGET, firmware=ARDUPILOT), vehicle, 11)
    patch = [
        MissionItem(seq=s, command=mavlink.MAV_CMD_NAV_LOITER_TIME, param1=30.0, x=43.6, y=1.5, z=40.0)
        for s in (4, 5, 6)
    ]
    run_ok(proto.Upload(patch, target=TARGET, firmware=ARDUPILOT, partial=True), vehicle, 12, **LOSSY)
    stored = vehicle.stored()
    assert [it.command for it in stored[4:7]] == [mavlink.MAV_CMD_NAV_LOITER_TIME] * 3
    assert holds(ARDUPILOT, items[:4] + items[7:], stored)


def test_items_must_be_numbered_in_order():
    with pytest.raises(ValueError, match="seq"):
        proto.Upload([MissionItem(seq=1, command=16)], target=TARGET)


# -- commands ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("command_supported", [True, False])
def test_set_current_uses_the_command_or_falls_back_to_mission_set_current(command_supported):
    vehicle = StubPeer(set_current_command=command_supported)
    run_ok(proto.Upload(make_items(10), target=TARGET, firmware=ARDUPILOT), vehicle, 13)
    op = cmd.SetCurrent(7, target=TARGET)
    run_ok(op, vehicle, 14)
    assert vehicle.sim.current_seq == 7
    assert op.legacy is (not command_supported)


def test_arm_is_retried_while_refused_and_reports_the_statustext_reason():
    vehicle = StubPeer(refuse_arm_until=3.0)
    op = cmd.Arm(True, target=TARGET)
    events, t = run_pair(op, vehicle, LossyNet(14))
    assert isinstance(outcome(events), Done) and vehicle.armed and op.attempts >= 3 and t >= 3.0
    never = StubPeer(refuse_arm_until=1e9)
    op = cmd.Arm(True, target=TARGET, timeouts=ProtocolTimeouts(arm_timeout=2.5))
    failed = outcome(run_pair(op, never, LossyNet(15))[0])
    assert isinstance(failed, Failed) and failed.result == "MAV_RESULT_FAILED" and not never.armed
    assert failed.reason == "Arm: Hardware safety switch" and "Hardware safety switch" in failed.message


def test_set_mode_is_confirmed_by_heartbeat_even_when_nothing_acks_it():
    vehicle = StubPeer()
    orig = vehicle.receive

    def no_acks(msg, now):
        return [m for m in orig(msg, now) if m.get_type() != "COMMAND_ACK"]

    vehicle.receive = no_acks
    run_ok(cmd.SetMode(2, target=TARGET, label="ALT_HOLD"), vehicle, 16, **LOSSY)
    assert vehicle.sim.mode == 2


def test_mission_start_pause_and_a_command_nobody_answers():
    vehicle = StubPeer(kind="rover")
    start = cmd.Command(mavlink.MAV_CMD_MISSION_START, target=TARGET)
    failed = outcome(run_pair(start, vehicle, LossyNet(17))[0])
    assert failed.result == "MAV_RESULT_FAILED"  # no mission yet
    run_ok(proto.Upload(make_items(5), target=TARGET, firmware=ARDUPILOT), vehicle, 18)
    run_ok(cmd.Arm(True, target=TARGET), vehicle, 18)
    run_ok(cmd.Command(mavlink.MAV_CMD_MISSION_START, target=TARGET), vehicle, 18, **LOSSY)
    assert vehicle.sim.mstate == "running"
    run_ok(cmd.Command(mavlink.MAV_CMD_DO_PAUSE_CONTINUE, (0,), target=TARGET), vehicle, 19)
    vehicle.alive = False
    failed = outcome(
        run_pair(
            cmd.Command(
                mavlink.MAV_CMD_DO_PAUSE_CONTINUE, (1,), target=TARGET, timeouts=ProtocolTimeouts(ack_timeout=0.1)
            ),
            vehicle,
            LossyNet(20),
        )[0]
    )
    assert failed.kind == "timeout" and "MAV_CMD_DO_PAUSE_CONTINUE" in failed.message


# -- the Link facade over an in-memory fleet (asyncio, real frames, no sockets) ----------------------


class FleetTransport(Transport):
    """Carries frames between a Link and stub vehicles through asyncio timers, with loss and delay."""

    def __init__(self, receiver, vehicles, *, seed: int = 0, loss: float = 0.0, dup: float = 0.0, max_delay=0.0):
        super().__init__(LinkURL(scheme="udpin", host="127.0.0.1", port=1), receiver)
        self.vehicles = {v.sysid: v for v in vehicles}
        self.net = LossyNet(seed, loss=loss, dup=dup, max_delay=max_delay)
        self._enc = {v.sysid: Encoder(sysid=v.sysid, compid=1) for v in vehicles}
        self._dec = {v.sysid: Decoder() for v in vehicles}
        self._loop = asyncio.get_running_loop()
        self._start = self._loop.time()
        self._task = self._loop.create_task(self._run())

    @property
    def peers(self):
        return tuple(self.vehicles)

    def _now(self) -> float:
        return self._loop.time() - self._start

    def _later(self, fn, *args) -> None:
        net = self.net
        for _ in range(2 if net.rng.random() < net.dup else 1):
            if net.rng.random() >= net.loss:
                self._loop.call_later(net.rng.random() * net.max_delay, fn, *args)

    def send(self, data: bytes, peer=None) -> None:
        for sysid in self.vehicles if peer is None else (peer,):
            self._later(self._deliver, sysid, data)

    def _deliver(self, sysid: int, data: bytes) -> None:
        vehicle = self.vehicles[sysid]
        for msg in self._dec[sysid].feed(data):
            self._reply(vehicle, vehicle.receive(msg, self._now()))

    def _reply(self, vehicle, msgs) -> None:
        for msg in msgs:
            if vehicle.alive and not self.closed:
                self._later(self._receiver, self._enc[vehicle.sysid].encode(msg), vehicle.sysid)

    async def _run(self) -> None:
        while not self.closed:
            for v in self.vehicles.values():
                self._reply(v, v.tick(self._now()))
            await asyncio.sleep(0.01)

    def close(self) -> None:
        super().close()
        self._task.cancel()


@contextlib.asynccontextmanager
async def fleet_link(vehicles, timeouts=None, **net):
    async def factory(receiver):
        return FleetTransport(receiver, vehicles, **net)

    link = Link(factory, heartbeat_interval=None, timeouts=timeouts)
    await link.open()
    try:
        yield link
    finally:
        await link.close()


async def test_concurrent_uploads_to_five_vehicles_on_one_lossy_link_all_verify():
    vehicles = [StubPeer(sysid=s, legacy_requests=s % 2 == 1) for s in range(1, 6)]
    items = make_items(20)
    async with fleet_link(vehicles, seed=21, **LOSSY) as link:
        await asyncio.gather(*(link.vehicles.wait(v.sysid, timeout=20) for v in vehicles))
        seen: dict[int, list[int]] = {v.sysid: [] for v in vehicles}
        stats = await asyncio.gather(
            *(
                link.mission.upload(v.sysid, items, progress=lambda p, s=v.sysid: seen[s].append(p.done))
                for v in vehicles
            )
        )
        assert [s.items for s in stats] == [20] * 5
        assert all(seen[v.sysid][-1] == 20 for v in vehicles)
        for got in await asyncio.gather(*(link.mission.verify(v.sysid, items) for v in vehicles)):
            assert len(got) == 20
        assert link.registry.get(3).kind == "copter" and link.registry.get(3).mode == "STABILIZE"


async def test_a_vehicle_that_drops_off_mid_upload_fails_alone():
    vehicles = [StubPeer(sysid=s) for s in (1, 2, 3)]
    orig = vehicles[1].receive

    def dying(msg, now):
        if msg.get_type() == "MISSION_ITEM_INT" and msg.seq == 10:
            vehicles[1].alive = False
        return orig(msg, now)

    vehicles[1].receive = dying
    items = make_items(30)
    async with fleet_link(vehicles, timeouts=ProtocolTimeouts(ack_timeout=0.5, item_timeout=0.1)) as link:
        for v in vehicles:
            await link.vehicles.wait(v.sysid, timeout=20)
        results = await asyncio.gather(*(link.mission.upload(v.sysid, items) for v in vehicles), return_exceptions=True)
    assert isinstance(results[0], TransferStats) and isinstance(results[2], TransferStats)
    err = results[1]
    assert isinstance(err, TransferTimeout) and err.sysid == 2 and err.origin == "upload"
    assert "after item 10 of 30" in str(err)
    assert len(vehicles[0].stored()) == 30 and len(vehicles[2].stored()) == 30


async def test_rejection_and_missing_vehicle_raise_typed_errors():
    async with fleet_link([StubPeer(sysid=1, deny_uploads=True)]) as link:
        await link.vehicles.wait(1, timeout=20)
        with pytest.raises(MissionRejected) as info:
            await link.mission.upload(1, make_items(3))
        assert info.value.result == "MAV_MISSION_DENIED" and info.value.sysid == 1
        with pytest.raises(VehicleNotFound):
            await link.vehicles.wait(9, timeout=0.3)
        with pytest.raises(VehicleNotFound):
            await link.mission.upload(9, make_items(3), boot_wait=0.3)  # not the 30 s a booting vehicle gets


async def test_commands_through_the_facade_and_the_event_stream():
    vehicle = StubPeer(sysid=4, kind="rover")
    async with fleet_link([vehicle]) as link:
        await link.vehicles.wait(4, timeout=20)
        collected = []

        async def collect():
            async with contextlib.aclosing(link.events()) as stream:
                async for ev in stream:
                    collected.append(ev)
                    if isinstance(ev, OperationEvent) and isinstance(ev.event, Done) and ev.event.op == "set_mode":
                        break

        task = asyncio.create_task(collect())
        await asyncio.sleep(0)
        await link.mission.upload(4, make_items(5))
        await link.command.set_mode(4, "auto")  # a rover takes AUTO disarmed, as ArduRover does
        await asyncio.wait_for(task, 20)
        assert vehicle.sim.mode == 10 and link.registry.get(4).mode == "AUTO"
        assert any(isinstance(e, OperationEvent) and isinstance(e.event, Progress) for e in collected)
        assert any(isinstance(e, Received) and e.msg.get_type() == "HEARTBEAT" for e in collected)
        assert not link.subscribers  # the finished stream unsubscribed itself
        assert await link.command.arm(4) == 1 and vehicle.armed
        await link.mission.start(4)
        await link.mission.set_current(4, 3)
        assert vehicle.sim.current_seq == 3
        await link.mission.pause(4)
        await link.mission.resume(4)
        with pytest.raises(CommandRejected, match="no mode 'takeoff'"):
            await link.command.set_mode(4, "takeoff")
        await link.command.disarm(4)
        assert not vehicle.armed


def test_nan_params_refused_as_ardupilot_does_name_the_item_and_finite_params_pass():
    # MAVLink's "not set" is NaN; ArduPilot refuses it, so the ArduPilot firmware sends 0 there
    items = [*make_items(4), MissionItem(seq=4, command=mavlink.MAV_CMD_NAV_LOITER_TIME, param1=5.0, x=43.6, y=1.5)]
    failed = outcome(run_pair(proto.Upload(items, target=TARGET), StubPeer(), LossyNet(40))[0])
    assert isinstance(failed, Failed) and failed.result == "MAV_MISSION_INVALID_PARAM1"
    assert "at item 0 (NAV_WAYPOINT)" in failed.message
    vehicle = StubPeer()
    run_ok(proto.Upload(items, target=TARGET, firmware=ARDUPILOT), vehicle, 41)
    assert vehicle.stored()[4].param2 == 0.0 and vehicle.stored()[1].param4 == 0.0


def test_set_current_on_a_firmware_without_the_command_sends_mission_set_current_at_once():
    vehicle = StubPeer(set_current_command=False)
    run_ok(proto.Upload(make_items(10), target=TARGET, firmware=ARDUPILOT), vehicle, 15)
    seen = []
    orig = vehicle.receive

    def noting(msg, now):
        seen.append(msg.get_type())
        return orig(msg, now)

    vehicle.receive = noting
    _, t = run_pair(cmd.SetCurrent(6, target=TARGET, legacy=True), vehicle, LossyNet(16))
    assert vehicle.sim.current_seq == 6 and "COMMAND_LONG" not in seen and t < 0.1
