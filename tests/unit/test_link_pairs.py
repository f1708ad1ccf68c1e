"""Pair tests: the GCS protocol operations against a small fake ArduPilot-like vehicle, over a fake
link that drops, duplicates and reorders frames (virtual time, seeded, no sockets)."""

from __future__ import annotations

import asyncio
import contextlib
import heapq
import itertools
import random

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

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


def ardupilot_keeps(item: MissionItem) -> MissionItem | int:
    """What ArduPilot stores of an item, for the commands these tests send (or the MAV_MISSION_RESULT
    refusing it): no NaN but in a waypoint's yaw, and a waypoint keeps only its whole-second delay."""
    for i, p in enumerate((item.param1, item.param2, item.param3, item.param4)):
        if p is None and not (i == 3 and item.command == mavlink.MAV_CMD_NAV_WAYPOINT):
            return mavlink.MAV_MISSION_INVALID_PARAM1 + i
    if item.command == mavlink.MAV_CMD_NAV_WAYPOINT and item.mission_type == 0:
        return MissionItem(
            seq=item.seq,
            command=item.command,
            frame=item.frame,
            param1=float(int(item.param1)),
            param2=0.0,
            param3=0.0,
            param4=0.0,
            x=item.x,
            y=item.y,
            z=item.z,
        )
    return item


class FakeVehicle:
    """A sans-IO vehicle with ArduPilot's habits: legacy MISSION_REQUEST, NaN params refused, items
    kept as ArduPilot keeps them, home replacing item 0, unacknowledged SET_MODE, arming refused with a
    STATUSTEXT until `arm_ready_at`."""

    def __init__(
        self,
        sysid: int = 1,
        *,
        legacy_requests: bool = True,
        replace_home: bool = True,
        set_current_command: bool = True,
        arm_ready_at: float = 0.0,
        reject_with: int | None = None,
        mav_type: int = mavlink.MAV_TYPE_QUADROTOR,
        strict: bool = False,
    ) -> None:
        # strict: ArduPilot 4.x exactly (MissionItemProtocol.cpp): a wrong item gets an
        # INVALID_SEQUENCE ack and no new request, re-requests come every 1 s, a final ACK is never
        # repeated, and reading is refused while receiving.
        self.sysid, self.compid = sysid, 1
        self.legacy, self.replace_home = legacy_requests, replace_home
        self.set_current_command, self.arm_ready_at, self.reject_with = set_current_command, arm_ready_at, reject_with
        self.mav_type, self.strict = mav_type, strict
        self.retry_s = 1.0 if strict else 0.25
        self.missions: dict[int, list[MissionItem]] = {0: [], 1: [], 2: []}
        self.current = 0
        self.custom_mode = 0
        self.armed = False
        self.alive = True
        self._rx: dict | None = None  # the upload being received
        self._last_done: tuple[int, int] | None = None  # (mission_type, last seq) of the last upload
        self.requests_sent = 0

    def _to_gcs(self, msg):
        # Everything a vehicle says to the GCS targets 255/190, as ArduPilot does.
        for name, value in (("target_system", 255), ("target_component", 190)):
            if name in msg.fieldnames:
                setattr(msg, name, value)
        return msg

    def heartbeat(self):
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0)
        return mavlink.MAVLink_heartbeat_message(
            self.mav_type, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, base, self.custom_mode, mavlink.MAV_STATE_STANDBY, 3
        )

    def _request(self, seq: int, mission_type: int):
        self.requests_sent += 1
        cls = mavlink.MAVLink_mission_request_message if self.legacy else mavlink.MAVLink_mission_request_int_message
        return self._to_gcs(cls(0, 0, seq, mission_type))

    def _ack(self, result: int, mission_type: int):
        return self._to_gcs(mavlink.MAVLink_mission_ack_message(0, 0, result, mission_type))

    def _cmd_ack(self, command: int, result: int):
        return self._to_gcs(mavlink.MAVLink_command_ack_message(command, result))

    def _stored(self, mission_type: int) -> list[MissionItem]:
        items = list(self.missions[mission_type])
        if self.replace_home and mission_type == 0 and items:
            items[0] = MissionItem(seq=0, command=16, frame=0, x=HOME[0] + 1e-4, y=HOME[1], z=HOME[2] - 3)
        return items

    def receive(self, msg, now: float) -> list:
        if not self.alive:
            return []
        if getattr(msg, "target_system", self.sysid) not in (0, self.sysid):
            return []
        kind = msg.get_type()
        mt = getattr(msg, "mission_type", 0)
        if kind in ("MISSION_COUNT", "MISSION_WRITE_PARTIAL_LIST"):
            if self.reject_with is not None:
                return [self._ack(self.reject_with, mt)]
            if kind == "MISSION_COUNT":
                first, end, count = 0, msg.count - 1, msg.count
                if count == 0:
                    self.missions[mt] = []
                    return [self._ack(mavlink.MAV_MISSION_ACCEPTED, mt)]
            else:
                first, end = msg.start_index, msg.end_index
                count = len(self.missions[mt])
            self._rx = {
                "type": mt,
                "next": first,
                "end": end,
                "count": count,
                "buf": {},
                "deadline": now + self.retry_s,
                "tries": 0,
                "partial": kind != "MISSION_COUNT",
            }
            return [self._request(first, mt)]
        if kind in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            rx = self._rx
            if rx is None or rx["type"] != mt:
                if self._last_done == (mt, msg.seq) and not self.strict:
                    return [self._ack(mavlink.MAV_MISSION_ACCEPTED, mt)]  # our ACK was lost: say it again
                return []
            if msg.seq != rx["next"]:
                if self.strict:
                    return [self._ack(mavlink.MAV_MISSION_INVALID_SEQUENCE, mt)]
                return [self._request(rx["next"], mt)]
            kept = ardupilot_keeps(MissionItem.from_wire(msg))
            if isinstance(kept, int):
                self._rx = None
                return [self._ack(kept, mt)]
            rx["buf"][msg.seq] = kept
            rx["next"] += 1
            rx["deadline"], rx["tries"] = now + self.retry_s, 0
            if rx["next"] > rx["end"]:
                if rx["partial"]:
                    items = list(self.missions[mt])
                    for seq, item in rx["buf"].items():
                        items[seq] = item
                else:
                    items = [rx["buf"][i] for i in range(rx["count"])]
                self.missions[mt] = items
                self._rx = None
                self._last_done = (mt, msg.seq)
                return [self._ack(mavlink.MAV_MISSION_ACCEPTED, mt)]
            return [self._request(rx["next"], mt)]
        if kind in ("MISSION_REQUEST_LIST", "MISSION_REQUEST_INT", "MISSION_REQUEST") and self._rx and self.strict:
            return [self._ack(mavlink.MAV_MISSION_DENIED, mt)]
        if kind == "MISSION_REQUEST_LIST":
            return [self._to_gcs(mavlink.MAVLink_mission_count_message(0, 0, len(self.missions[mt]), mt))]
        if kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            items = self._stored(mt)
            if msg.seq >= len(items):
                return [self._ack(mavlink.MAV_MISSION_INVALID_SEQUENCE, mt)]
            wire = items[msg.seq].to_wire(255, 190)
            wire.mission_type = mt
            return [wire]
        if kind == "MISSION_CLEAR_ALL":
            self.missions[mt] = []
            return [self._ack(mavlink.MAV_MISSION_ACCEPTED, mt)]
        if kind == "MISSION_SET_CURRENT":
            self.current = msg.seq
            return [self._current()]
        if kind == "SET_MODE":
            self.custom_mode = msg.custom_mode  # ArduPilot: no answer; the next heartbeat tells
            return []
        if kind == "COMMAND_LONG":
            return self._command(msg, now)
        return []

    def _current(self):
        return mavlink.MAVLink_mission_current_message(self.current, max(len(self.missions[0]) - 1, 0))

    def _command(self, msg, now: float) -> list:
        c = msg.command
        if c == mavlink.MAV_CMD_DO_SET_MISSION_CURRENT:
            if not self.set_current_command:
                return [self._cmd_ack(c, mavlink.MAV_RESULT_UNSUPPORTED)]
            self.current = int(msg.param1)
            return [self._cmd_ack(c, mavlink.MAV_RESULT_ACCEPTED), self._current()]
        if c == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            if msg.param1 == 1 and now < self.arm_ready_at:
                text = mavlink.MAVLink_statustext_message(mavlink.MAV_SEVERITY_CRITICAL, b"Arm: Waiting for GPS lock")
                return [text, self._cmd_ack(c, mavlink.MAV_RESULT_FAILED)]
            self.armed = msg.param1 == 1
            return [self._cmd_ack(c, mavlink.MAV_RESULT_ACCEPTED)]
        if c == mavlink.MAV_CMD_MISSION_START:
            return [self._cmd_ack(c, mavlink.MAV_RESULT_ACCEPTED if self.armed else mavlink.MAV_RESULT_FAILED)]
        if c == mavlink.MAV_CMD_DO_PAUSE_CONTINUE:
            return [self._cmd_ack(c, mavlink.MAV_RESULT_ACCEPTED)]
        if c == mavlink.MAV_CMD_DO_SET_MODE:
            self.custom_mode = int(msg.param2)
            return [self._cmd_ack(c, mavlink.MAV_RESULT_ACCEPTED)]
        return [self._cmd_ack(c, mavlink.MAV_RESULT_UNSUPPORTED)]

    def tick(self, now: float) -> list:
        rx = self._rx
        if not self.alive or rx is None or now < rx["deadline"]:
            return []
        rx["tries"] += 1
        if rx["tries"] > (8 if self.strict else 5):
            self._rx = None
            return [self._ack(mavlink.MAV_MISSION_OPERATION_CANCELLED, rx["type"])]
        rx["deadline"] = now + self.retry_s
        return [self._request(rx["next"], rx["type"])]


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


def run_pair(op, vehicle: FakeVehicle, net: LossyNet, *, limit: float = 120.0, dt: float = 0.005):
    """Drive one GCS operation against the vehicle until it finishes; returns (events, end time)."""
    gcs_enc, gcs_dec = Encoder(), Decoder()
    veh_enc, veh_dec = Encoder(sysid=vehicle.sysid, compid=1), Decoder()
    events: list = []
    now = 0.0

    def out(step):
        for m in step.send:
            net.push(gcs_enc.encode(m), now, "vehicle")
        events.extend(step.events)

    out(op.start(now))
    next_hb = 0.0
    while not op.finished and now < limit:
        now += dt
        if now >= next_hb:
            net.push(veh_enc.encode(vehicle.heartbeat()), now, "gcs")
            next_hb = now + 1.0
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
    return events, now


def outcome(events):
    final = [e for e in events if isinstance(e, Done | Failed)]
    assert len(final) == 1, events
    return final[0]


LOSSY = {"loss": 0.2, "dup": 0.1, "max_delay": 0.03}


# -- upload / download -----------------------------------------------------------------------------


def test_upload_then_download_on_a_perfect_link_is_exact_and_quick():
    vehicle, items = FakeVehicle(), make_items(100)
    events, t = run_pair(proto.Upload(items, target=TARGET, firmware=ARDUPILOT), vehicle, LossyNet(1))
    done = outcome(events)
    assert isinstance(done, Done) and done.value.items == 100 and done.value.resent == 0
    assert t < 1.5  # 100 round trips of 1-2 ms each, no waiting on timers
    assert [p.done for p in events if isinstance(p, Progress)] == list(range(1, 101))
    assert holds(ARDUPILOT, items, vehicle.missions[0])
    events, _ = run_pair(proto.Download(target=TARGET), vehicle, LossyNet(2))
    got = outcome(events).value
    assert len(got) == 100
    assert not equal_on_wire(got[0], items[0])  # the vehicle put its home at item 0
    assert holds(ARDUPILOT, items, got)


@pytest.mark.parametrize("seed", range(12))
def test_upload_and_verify_complete_under_20_percent_loss_duplicates_and_reordering(seed):
    vehicle, items, net = (
        FakeVehicle(legacy_requests=seed % 2 == 0),
        make_items(40),
        LossyNet(seed, **LOSSY),
    )
    events, _ = run_pair(proto.Upload(items, target=TARGET, firmware=ARDUPILOT), vehicle, net)
    assert isinstance(outcome(events), Done), outcome(events)
    assert net.dropped > 0
    assert holds(ARDUPILOT, items, vehicle.missions[0])
    events, _ = run_pair(proto.Download(target=TARGET), vehicle, LossyNet(seed + 100, **LOSSY))
    got = outcome(events).value
    assert len(got) == len(items)
    assert holds(ARDUPILOT, items, got)


@pytest.mark.parametrize("seed", range(12))
def test_strict_ardupilot_behaviour_under_loss_still_uploads_and_verifies(seed):
    vehicle, items, net = FakeVehicle(strict=True), make_items(40), LossyNet(seed + 50, **LOSSY)
    op = proto.Upload(items, target=TARGET, firmware=ARDUPILOT)
    done = outcome(run_pair(op, vehicle, net)[0])
    assert isinstance(done, Done), done
    assert holds(ARDUPILOT, items, vehicle.missions[0])
    events, _ = run_pair(proto.Download(target=TARGET), vehicle, LossyNet(seed + 150, **LOSSY))
    assert len(outcome(events).value) == 40


def test_a_lost_final_ack_that_ardupilot_never_repeats_is_settled_by_reading_back():
    vehicle, items = FakeVehicle(strict=True), make_items(8)
    orig = vehicle.receive

    def lose_final_ack(msg, now):
        out = orig(msg, now)
        if msg.get_type() == "MISSION_ITEM_INT" and msg.seq == 7:
            return [m for m in out if m.get_type() != "MISSION_ACK"]
        return out

    vehicle.receive = lose_final_ack
    done = outcome(run_pair(proto.Upload(items, target=TARGET, firmware=ARDUPILOT), vehicle, LossyNet(30))[0])
    assert isinstance(done, Done) and done.value.confirmed_by_download
    assert 2.9 < done.value.seconds < 3.5  # two ack timeouts, then a quick read-back
    # ...and a read-back that shows other items is a failure, not a success.
    vehicle2 = FakeVehicle(strict=True)
    orig2 = vehicle2.receive

    def lose_and_garble(msg, now):
        out = orig2(msg, now)
        if msg.get_type() == "MISSION_ITEM_INT" and msg.seq == 7:
            vehicle2.missions[0][3] = MissionItem(seq=3, command=21)
            return [m for m in out if m.get_type() != "MISSION_ACK"]
        return out

    vehicle2.receive = lose_and_garble
    failed = outcome(run_pair(proto.Upload(items, target=TARGET, firmware=ARDUPILOT), vehicle2, LossyNet(31))[0])
    assert isinstance(failed, Failed) and "read back is not the one sent" in failed.message


def test_a_lost_last_item_found_while_reading_back_is_sent_again():
    vehicle, items = FakeVehicle(strict=True), make_items(6)
    vehicle.retry_s = 60.0  # the vehicle never asks again by itself
    orig, dropped = vehicle.receive, []

    def lose_last_item_twice(msg, now):
        if msg.get_type() == "MISSION_ITEM_INT" and msg.seq == 5 and len(dropped) < 2:
            dropped.append(now)
            return []
        return orig(msg, now)

    vehicle.receive = lose_last_item_twice
    done = outcome(run_pair(proto.Upload(items, target=TARGET, firmware=ARDUPILOT), vehicle, LossyNet(32))[0])
    assert isinstance(done, Done) and not done.value.confirmed_by_download  # the real ACK came in the end
    assert len(dropped) == 2 and len(vehicle.missions[0]) == 6


def test_upload_to_a_vehicle_that_vanishes_mid_transfer_times_out_with_where_it_stopped():
    vehicle, items = FakeVehicle(), make_items(50)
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
    vehicle = FakeVehicle(reject_with=mavlink.MAV_MISSION_NO_SPACE)
    failed = outcome(run_pair(proto.Upload(make_items(5), target=TARGET), vehicle, LossyNet(4))[0])
    assert isinstance(failed, Failed) and failed.kind == "rejected" and failed.result == "MAV_MISSION_NO_SPACE"


def test_vehicle_that_never_answers_count_times_out_after_the_spec_retries():
    vehicle = FakeVehicle()
    vehicle.alive = False
    timeouts = ProtocolTimeouts(ack_timeout=0.1, retries=3)
    events, t = run_pair(proto.Upload(make_items(3), target=TARGET, timeouts=timeouts), vehicle, LossyNet(5))
    failed = outcome(events)
    assert failed.kind == "timeout" and "no MISSION_REQUEST after MISSION_COUNT" in failed.message
    assert 0.39 < t < 0.5  # 1 try + 3 retries of 100 ms


def test_empty_upload_and_clear_and_fence_mission_type_stay_separate():
    vehicle = FakeVehicle()
    fence = make_items(4, mission_type=mavlink.MAV_MISSION_TYPE_FENCE)
    assert isinstance(
        outcome(run_pair(proto.Upload(make_items(6), target=TARGET, firmware=ARDUPILOT), vehicle, LossyNet(6))[0]),
        Done,
    )
    op = proto.Upload(fence, target=TARGET, firmware=ARDUPILOT, mission_type=mavlink.MAV_MISSION_TYPE_FENCE)
    assert isinstance(outcome(run_pair(op, vehicle, LossyNet(7))[0]), Done)
    assert len(vehicle.missions[0]) == 6 and len(vehicle.missions[1]) == 4
    assert isinstance(outcome(run_pair(proto.Clear(target=TARGET), vehicle, LossyNet(8))[0]), Done)
    assert vehicle.missions[0] == [] and len(vehicle.missions[1]) == 4
    assert outcome(run_pair(proto.Download(target=TARGET), vehicle, LossyNet(9))[0]).value == ()
    assert isinstance(
        outcome(run_pair(proto.Upload([], target=TARGET, firmware=ARDUPILOT), vehicle, LossyNet(10))[0]),
        Done,
    )


def test_partial_write_replaces_only_its_range():
    vehicle, items = FakeVehicle(), make_items(10)
    run_pair(proto.Upload(items, target=TARGET, firmware=ARDUPILOT), vehicle, LossyNet(11))
    patch = [
        MissionItem(seq=s, command=mavlink.MAV_CMD_NAV_LOITER_TIME, param1=30.0, x=43.6, y=1.5, z=40.0)
        for s in (4, 5, 6)
    ]
    events, _ = run_pair(
        proto.Upload(patch, target=TARGET, firmware=ARDUPILOT, partial=True),
        vehicle,
        LossyNet(12, **LOSSY),
    )
    assert isinstance(outcome(events), Done)
    stored = vehicle.missions[0]
    assert [it.command for it in stored[4:7]] == [mavlink.MAV_CMD_NAV_LOITER_TIME] * 3
    assert holds(ARDUPILOT, items[:4] + items[7:], stored)


def test_items_must_be_numbered_in_order():
    with pytest.raises(ValueError, match="seq"):
        proto.Upload([MissionItem(seq=1, command=16)], target=TARGET)


# -- commands ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("command_supported", [True, False])
def test_set_current_uses_the_command_or_falls_back_to_mission_set_current(command_supported):
    vehicle = FakeVehicle(set_current_command=command_supported)
    op = cmd.SetCurrent(7, target=TARGET)
    events, _ = run_pair(op, vehicle, LossyNet(13, **LOSSY))
    assert isinstance(outcome(events), Done) and vehicle.current == 7
    assert op.legacy is (not command_supported)


def test_arm_is_retried_while_refused_and_reports_the_statustext_reason():
    vehicle = FakeVehicle(arm_ready_at=3.0)
    op = cmd.Arm(True, target=TARGET)
    events, t = run_pair(op, vehicle, LossyNet(14))
    assert isinstance(outcome(events), Done) and vehicle.armed and op.attempts >= 3 and t >= 3.0
    never = FakeVehicle(arm_ready_at=1e9)
    op = cmd.Arm(True, target=TARGET, timeouts=ProtocolTimeouts(arm_timeout=2.5))
    failed = outcome(run_pair(op, never, LossyNet(15))[0])
    assert isinstance(failed, Failed) and failed.result == "MAV_RESULT_FAILED"
    assert failed.reason == "Arm: Waiting for GPS lock" and "Waiting for GPS lock" in failed.message


def test_set_mode_is_confirmed_by_heartbeat_even_when_nothing_acks_it():
    vehicle = FakeVehicle()
    orig = vehicle._command
    vehicle._command = lambda msg, now: [] if msg.command == mavlink.MAV_CMD_DO_SET_MODE else orig(msg, now)
    events, _ = run_pair(cmd.SetMode(3, target=TARGET, label="AUTO"), vehicle, LossyNet(16, **LOSSY))
    assert isinstance(outcome(events), Done) and vehicle.custom_mode == 3


def test_mission_start_pause_and_a_command_nobody_answers():
    vehicle = FakeVehicle()
    failed = outcome(run_pair(cmd.Command(mavlink.MAV_CMD_MISSION_START, target=TARGET), vehicle, LossyNet(17))[0])
    assert failed.result == "MAV_RESULT_FAILED"  # not armed
    vehicle.armed = True
    assert isinstance(
        outcome(run_pair(cmd.Command(mavlink.MAV_CMD_MISSION_START, target=TARGET), vehicle, LossyNet(18, **LOSSY))[0]),
        Done,
    )
    assert isinstance(
        outcome(
            run_pair(cmd.Command(mavlink.MAV_CMD_DO_PAUSE_CONTINUE, (0,), target=TARGET), vehicle, LossyNet(19))[0]
        ),
        Done,
    )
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
    """Carries frames between a Link and fake vehicles through asyncio timers, with loss and delay."""

    def __init__(
        self,
        receiver,
        vehicles,
        *,
        seed: int = 0,
        loss: float = 0.0,
        dup: float = 0.0,
        max_delay: float = 0.0,
        heartbeat: float = 0.2,
    ) -> None:
        super().__init__(LinkURL(scheme="udpin", host="127.0.0.1", port=1), receiver)
        self.vehicles = {v.sysid: v for v in vehicles}
        self.net = LossyNet(seed, loss=loss, dup=dup, max_delay=max_delay)
        self._enc = {v.sysid: Encoder(sysid=v.sysid, compid=1) for v in vehicles}
        self._dec = {v.sysid: Decoder() for v in vehicles}
        self._loop = asyncio.get_running_loop()
        self._task = self._loop.create_task(self._run(heartbeat))

    @property
    def peers(self):
        return tuple(self.vehicles)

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
            self._reply(vehicle, vehicle.receive(msg, self._loop.time()))

    def _reply(self, vehicle, msgs) -> None:
        for msg in msgs:
            if vehicle.alive and not self.closed:
                self._later(self._receiver, self._enc[vehicle.sysid].encode(msg), vehicle.sysid)

    async def _run(self, heartbeat: float) -> None:
        next_hb = 0.0
        while not self.closed:
            now = self._loop.time()
            for v in self.vehicles.values():
                self._reply(v, v.tick(now))
                if now >= next_hb:
                    self._reply(v, [v.heartbeat()])
            if now >= next_hb:
                next_hb = now + heartbeat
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
    vehicles = [FakeVehicle(sysid=s, legacy_requests=s % 2 == 1) for s in range(1, 6)]
    for v in vehicles:
        # real time here, not virtual: ArduPilot's own 1 s re-request, so that a loaded machine's stalled
        # event loop does not read as five lost requests in a row
        v.retry_s = 1.0
    items = make_items(20)
    async with fleet_link(vehicles, seed=21, **LOSSY) as link:
        await asyncio.gather(*(link.wait_vehicle(v.sysid, timeout=20) for v in vehicles))
        seen: dict[int, list[int]] = {v.sysid: [] for v in vehicles}
        stats = await asyncio.gather(
            *(link.upload(v.sysid, items, progress=lambda p, s=v.sysid: seen[s].append(p.done)) for v in vehicles)
        )
        assert [s.items for s in stats] == [20] * 5
        assert all(seen[v.sysid][-1] == 20 for v in vehicles)
        for got in await asyncio.gather(*(link.verify(v.sysid, items) for v in vehicles)):
            assert len(got) == 20
        assert link.registry.get(3).kind == "copter" and link.registry.get(3).mode == "STABILIZE"


async def test_a_vehicle_that_drops_off_mid_upload_fails_alone():
    vehicles = [FakeVehicle(sysid=s) for s in (1, 2, 3)]
    orig = vehicles[1].receive

    def dying(msg, now):
        if msg.get_type() == "MISSION_ITEM_INT" and msg.seq == 10:
            vehicles[1].alive = False
        return orig(msg, now)

    vehicles[1].receive = dying
    items = make_items(30)
    async with fleet_link(vehicles, timeouts=ProtocolTimeouts(ack_timeout=0.5, item_timeout=0.1)) as link:
        for v in vehicles:
            await link.wait_vehicle(v.sysid, timeout=20)
        results = await asyncio.gather(*(link.upload(v.sysid, items) for v in vehicles), return_exceptions=True)
    assert isinstance(results[0], TransferStats) and isinstance(results[2], TransferStats)
    err = results[1]
    assert isinstance(err, TransferTimeout) and err.sysid == 2 and err.origin == "upload"
    assert "after item 10 of 30" in str(err)
    assert len(vehicles[0].missions[0]) == 30 and len(vehicles[2].missions[0]) == 30


async def test_rejection_and_missing_vehicle_raise_typed_errors():
    async with fleet_link([FakeVehicle(sysid=1, reject_with=mavlink.MAV_MISSION_DENIED)]) as link:
        await link.wait_vehicle(1, timeout=20)
        with pytest.raises(MissionRejected) as info:
            await link.upload(1, make_items(3))
        assert info.value.result == "MAV_MISSION_DENIED" and info.value.sysid == 1
        with pytest.raises(VehicleNotFound):
            await link.wait_vehicle(9, timeout=0.3)
        with pytest.raises(VehicleNotFound):
            await link.upload(9, make_items(3), boot_wait=0.3)  # not the 30 s a booting vehicle gets


async def test_commands_through_the_facade_and_the_event_stream():
    vehicle = FakeVehicle(sysid=4, mav_type=mavlink.MAV_TYPE_GROUND_ROVER, arm_ready_at=0.0)
    async with fleet_link([vehicle]) as link:
        await link.wait_vehicle(4, timeout=20)
        collected = []

        async def collect():
            async with contextlib.aclosing(link.events()) as stream:
                async for ev in stream:
                    collected.append(ev)
                    if isinstance(ev, OperationEvent) and isinstance(ev.event, Done) and ev.event.op == "set_mode":
                        break

        task = asyncio.create_task(collect())
        await asyncio.sleep(0)
        await link.upload(4, make_items(5))
        await link.set_mode(4, "auto")
        await asyncio.wait_for(task, 20)
        assert vehicle.custom_mode == 10 and link.registry.get(4).mode == "AUTO"
        assert any(isinstance(e, OperationEvent) and isinstance(e.event, Progress) for e in collected)
        assert any(isinstance(e, Received) and e.msg.get_type() == "HEARTBEAT" for e in collected)
        assert not link._subscribers  # the finished stream unsubscribed itself
        assert await link.arm(4) == 1 and vehicle.armed
        await link.start_mission(4)
        await link.set_current(4, 3)
        assert vehicle.current == 3
        await link.pause(4)
        await link.resume(4)
        with pytest.raises(CommandRejected, match="no mode 'takeoff'"):
            await link.set_mode(4, "takeoff")
        await link.disarm(4)
        assert not vehicle.armed


def test_nan_params_refused_as_ardupilot_does_name_the_item_and_finite_params_pass():
    # MAVLink's "not set" is NaN; ArduPilot refuses it, so the ArduPilot firmware sends 0 there
    items = [*make_items(4), MissionItem(seq=4, command=mavlink.MAV_CMD_NAV_LOITER_TIME, param1=5.0, x=43.6, y=1.5)]
    failed = outcome(run_pair(proto.Upload(items, target=TARGET), FakeVehicle(), LossyNet(40))[0])
    assert isinstance(failed, Failed) and failed.result == "MAV_MISSION_INVALID_PARAM1"
    assert "at item 0 (NAV_WAYPOINT)" in failed.message
    vehicle = FakeVehicle()
    assert isinstance(
        outcome(run_pair(proto.Upload(items, target=TARGET, firmware=ARDUPILOT), vehicle, LossyNet(41))[0]),
        Done,
    )
    assert vehicle.missions[0][4].param2 == 0.0 and vehicle.missions[0][1].param4 == 0.0
