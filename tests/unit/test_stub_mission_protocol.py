"""The stub's vehicle-side mission protocol, without sockets: ArduPilot 4.7's behaviours (as
measured on SITL), then whole transfers against a fake link that drops, duplicates and reorders."""

from __future__ import annotations

import random
from dataclasses import dataclass, field

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_stub.mission_protocol import RETRY_S, TIMEOUT_S, Item, MissionServer
from sitl_stub.transport import Encoder, make_parser

M = mavlink


def wire(msg: mavlink.MAVLink_message, sysid: int = 255, compid: int = 190) -> mavlink.MAVLink_message:
    """Round-trip through real bytes, so messages carry their source ids like on a link."""
    data = Encoder(sysid, compid).encode(msg)
    (out,) = make_parser(None).parse_buffer(data)
    return out


def item(
    seq: int, *, cmd: int = M.MAV_CMD_NAV_WAYPOINT, lat: float = 43.5 + 0.001, z: float = 20.0, mtype: int = 0
) -> mavlink.MAVLink_message:
    return M.MAVLink_mission_item_int_message(
        1,
        1,
        seq,
        M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        cmd,
        0,
        1,
        0,
        0,
        0,
        0,
        round((lat + seq * 1e-4) * 1e7),
        14740000 + seq,
        z,
        mtype,
    )


def types(step) -> list[str]:
    return [m.get_type() for m in step.send]


def upload(server: MissionServer, msgs: list, now: float = 0.0, mtype: int = 0):
    step = server.handle(wire(M.MAVLink_mission_count_message(1, 1, len(msgs), mtype)), now)
    for m in msgs:
        assert types(step) == ["MISSION_REQUEST_INT"]
        step = server.handle(wire(m), now)
    return step


HOME = Item(seq=0, frame=M.MAV_FRAME_GLOBAL, command=16, x=435650000, y=14740000, z=150.0)


def test_upload_then_download_replaces_seq0_with_home():
    s = MissionServer(sysid=1, home=HOME)
    step = upload(s, [item(0, lat=10.0), item(1), item(2)])
    assert types(step) == ["MISSION_ACK"] and step.send[0].type == M.MAV_MISSION_ACCEPTED
    assert step.send[0].target_system == 255 and step.send[0].target_component == 190
    assert [e.how for e in step.events] == ["uploaded"] and [t for _, t in step.texts] == ["Flight plan received"]
    # download: count includes home, seq 0 is home whatever was uploaded there
    (count,) = s.handle(wire(M.MAVLink_mission_request_list_message(1, 1, 0)), 1.0).send
    assert count.get_type() == "MISSION_COUNT" and count.count == 3
    (home,) = s.handle(wire(M.MAVLink_mission_request_int_message(1, 1, 0, 0)), 1.0).send
    assert (home.x, home.y, home.z, home.frame) == (435650000, 14740000, 150.0, M.MAV_FRAME_GLOBAL)
    (it2,) = s.handle(wire(M.MAVLink_mission_request_int_message(1, 1, 2, 0)), 1.0).send
    # as ArduPilot keeps it: a relative frame without _INT, autocontinue 1, the position as sent
    assert (it2.get_type(), it2.x, it2.z, it2.frame) == (
        "MISSION_ITEM_INT",
        item(2).x,
        20.0,
        M.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    )


def test_a_vehicle_without_home_counts_nothing_and_item_0_reads_zeros():
    s = MissionServer(sysid=1)
    (count,) = s.handle(wire(M.MAVLink_mission_request_list_message(1, 1, 0)), 0.0).send
    assert count.count == 0  # measured: before a GPS fix ArduPilot holds no item at all
    upload(s, [item(0), item(1)])
    (home,) = s.handle(wire(M.MAVLink_mission_request_int_message(1, 1, 0, 0)), 1.0).send
    assert (home.x, home.y, home.z, home.command) == (0, 0, 0.0, 16)
    s.home_set(HOME)
    assert s.count() == 2 and s.items()[0].x == HOME.x
    s.handle(wire(M.MAVLink_mission_clear_all_message(1, 1, 0)), 2.0)
    assert s.count() == 0  # a cleared mission has no home item either (measured)


def test_missing_item_is_requested_again_after_1s_and_cancelled_after_8s_silence():
    s = MissionServer(sysid=1, home=HOME)
    s.handle(wire(M.MAVLink_mission_count_message(1, 1, 3, 0)), 100.0)
    assert types(s.tick(100.0 + RETRY_S - 0.01)) == []
    again = s.tick(100.0 + RETRY_S)
    assert types(again) == ["MISSION_REQUEST_INT"] and again.send[0].seq == 0
    s.handle(wire(item(0)), 102.0)  # heard: the 8 s count restarts here
    assert all(t == "MISSION_REQUEST_INT" for t in types(s.tick(102.0 + TIMEOUT_S - 0.1)))
    step = s.tick(102.0 + TIMEOUT_S)
    (ack,) = step.send
    assert ack.get_type() == "MISSION_ACK" and ack.type == M.MAV_MISSION_OPERATION_CANCELLED
    assert [t for _, t in step.texts] == ["Mission upload timeout"]
    assert not s.busy and s.count() == 1  # home, and the item 0 written before the silence


def test_out_of_order_item_is_dropped_and_re_requested():
    s = MissionServer(sysid=1)
    s.handle(wire(M.MAVLink_mission_count_message(1, 1, 3, 0)), 0.0)
    s.handle(wire(item(0)), 0.0)
    step = s.handle(wire(item(2)), 0.0)
    assert types(step) == ["MISSION_REQUEST_INT"] and step.send[0].seq == 1
    assert s.stats["dropped_out_of_order"] == 1
    s.handle(wire(item(1)), 0.0)
    assert s.handle(wire(item(2)), 0.0).send[0].type == M.MAV_MISSION_ACCEPTED


def test_legacy_mission_item_accepted_and_legacy_request_answered_with_mission_item():
    s = MissionServer(sysid=1, legacy_requests=True)
    step = s.handle(wire(M.MAVLink_mission_count_message(1, 1, 2, 0)), 0.0)
    assert types(step) == ["MISSION_REQUEST"]  # msg 40, as ArduPilot 4.x asks
    for seq in (0, 1):
        legacy = M.MAVLink_mission_item_message(1, 1, seq, 3, 16, 0, 1, 0, 0, 0, 0, 43.5651234, 1.4741234, 30.0, 0)
        step = s.handle(wire(legacy), 0.0)
    assert step.send[0].type == M.MAV_MISSION_ACCEPTED
    # float32 degrees times 1e7 in float arithmetic: a few mm lost, why MISSION_ITEM_INT exists
    assert abs(s.items()[1].x - 435651234) <= 40 and abs(s.items()[1].y - 14741234) <= 40
    assert s.items()[1].x % 32 == 0  # float32 above 2**28 steps by 32: the product was a float
    (back,) = s.handle(wire(M.MAVLink_mission_request_message(1, 1, 1, 0)), 0.0).send
    assert back.get_type() == "MISSION_ITEM" and back.x == pytest.approx(43.5651234)


def test_legacy_mission_item_with_a_nan_position_is_refused():
    s = MissionServer(sysid=1, home=HOME)
    s.handle(wire(M.MAVLink_mission_count_message(1, 1, 2, 0)), 0.0)
    s.handle(wire(M.MAVLink_mission_item_message(1, 1, 0, 0, 16, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0)), 0.0)
    nan = float("nan")
    step = s.handle(wire(M.MAVLink_mission_item_message(1, 1, 1, 3, 16, 0, 1, 0, 0, 0, 0, nan, 1.0, 5, 0)), 0.0)
    assert step.send[0].type == M.MAV_MISSION_INVALID_PARAM5_X and not s.busy


def test_partial_write_replaces_only_its_range():
    s = MissionServer(sysid=1, home=HOME)
    upload(s, [item(0), item(1), item(2), item(3)])
    step = s.handle(wire(M.MAVLink_mission_write_partial_list_message(1, 1, 2, 2, 0)), 0.0)
    assert types(step) == ["MISSION_REQUEST_INT"] and step.send[0].seq == 2
    step = s.handle(wire(item(2, z=55.0)), 0.0)
    assert step.send[0].type == M.MAV_MISSION_ACCEPTED and step.events[0].how == "partial"
    assert [it.z for it in s.items()[1:]] == [20.0, 55.0, 20.0]
    bad = s.handle(wire(M.MAVLink_mission_write_partial_list_message(1, 1, 3, 9, 0)), 0.0)
    assert bad.send[0].type == M.MAV_MISSION_ERROR and [t for _, t in bad.texts] == ["Flight plan update rejected"]


def vertex(seq: int, n: int = 3) -> mavlink.MAVLink_message:
    return M.MAVLink_mission_item_int_message(
        1,
        1,
        seq,
        M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
        0,
        1,
        n,
        2,
        3,
        4,
        435650000 + 1000 * (seq % 2),
        14740000 + 1000 * (seq // 2),
        12.5,
        1,
    )


def test_mission_fence_rally_are_separate_and_clear_all():
    s = MissionServer(sysid=1, home=HOME)
    upload(s, [item(0), item(1)])
    fence = [vertex(i) for i in range(3)]
    step = upload(s, fence, mtype=1)
    assert step.send[0].type == M.MAV_MISSION_ACCEPTED and [t for _, t in step.texts] == ["Fence Indexed OK"]
    assert (s.count(0), s.count(1), s.count(2)) == (2, 3, 0)
    kept = s.items(1)[0]  # no home in a fence list; frame 0, no altitude, param1 only, autocontinue 0
    assert (kept.x, kept.frame, kept.z, kept.param1, kept.param2, kept.autocontinue) == (
        fence[0].x,
        0,
        0.0,
        3.0,
        0.0,
        0,
    )
    step = s.handle(wire(M.MAVLink_mission_clear_all_message(1, 1, 1)), 0.0)
    assert step.send[0].type == M.MAV_MISSION_ACCEPTED and (s.count(0), s.count(1)) == (2, 0)
    s.running = True  # in AUTO with the mission running: ArduPilot cannot clear it (ERROR, measured)
    assert s.handle(wire(M.MAVLink_mission_clear_all_message(1, 1, 0)), 0.0).send[0].type == M.MAV_MISSION_ERROR
    s.running = False
    s.handle(wire(M.MAVLink_mission_clear_all_message(1, 1, M.MAV_MISSION_TYPE_ALL)), 0.0)
    assert s.count(0) == 0 and s.items(0) == ()
    odd = s.handle(wire(M.MAVLink_mission_request_list_message(1, 1, 7)), 0.0)
    assert odd.send[0].type == M.MAV_MISSION_UNSUPPORTED


def test_second_gcs_is_denied_while_an_upload_runs_and_bad_requests_get_errors():
    s = MissionServer(sysid=1, home=HOME)
    s.handle(wire(M.MAVLink_mission_count_message(1, 1, 2, 0)), 0.0)
    other = s.handle(wire(M.MAVLink_mission_count_message(1, 1, 2, 0), sysid=254), 0.0)
    assert other.send[0].type == M.MAV_MISSION_DENIED
    assert (
        s.handle(wire(M.MAVLink_mission_request_list_message(1, 1, 0), sysid=254), 0.0).send[0].type
        == M.MAV_MISSION_DENIED
    )  # no download while an upload runs
    full = s.handle(wire(M.MAVLink_mission_count_message(1, 1, 651, 0)), 0.0)
    assert full.send[0].type == M.MAV_MISSION_NO_SPACE and full.texts[0][1] == "Only 650 items are supported"
    for mtype, size in ((1, 70), (2, 46)):
        step = s.handle(wire(M.MAVLink_mission_count_message(1, 1, size + 1, mtype)), 0.0)
        assert step.texts[0][1] == f"Only {size} items are supported"
    bad = s.handle(wire(M.MAVLink_mission_request_int_message(1, 1, 3, 0)), 0.0).send
    assert [m.get_type() for m in bad] == ["MISSION_COUNT", "MISSION_ACK"]  # the real size first
    assert bad[0].count == 1 and bad[1].type == M.MAV_MISSION_INVALID_SEQUENCE
    assert s.handle(wire(M.MAVLink_mission_count_message(1, 1, 0, 0)), 0.0).send[0].type == M.MAV_MISSION_ACCEPTED


def test_while_booting_mission_count_gets_no_space_only_0_items():
    s = MissionServer(sysid=1)
    s.booting = True
    step = s.handle(wire(M.MAVLink_mission_count_message(1, 1, 2, 0)), 0.0)
    assert types(step) == ["MISSION_ACK"] and step.send[0].type == M.MAV_MISSION_NO_SPACE
    assert step.texts == [(M.MAV_SEVERITY_WARNING, "Only 0 items are supported")]
    s.booting = False
    assert types(s.handle(wire(M.MAVLink_mission_count_message(1, 1, 2, 0)), 0.0)) == ["MISSION_REQUEST_INT"]


def test_a_refused_item_ends_the_upload_leaving_new_items_over_the_old_mission():
    s = MissionServer(sysid=1, home=HOME)
    upload(s, [item(0), item(1, z=11.0), item(2, z=12.0), item(3, z=13.0)])
    s.handle(wire(M.MAVLink_mission_count_message(1, 1, 3, 0)), 1.0)  # truncates to 3 items at once
    s.handle(wire(item(0)), 1.0)
    s.handle(wire(item(1, z=21.0)), 1.0)
    nan = float("nan")
    bad = M.MAVLink_mission_item_int_message(1, 1, 2, 6, M.MAV_CMD_DO_CHANGE_SPEED, 0, 1, nan, 5, 0, 0, 0, 0, 0, 0)
    step = s.handle(wire(bad), 1.0)
    assert step.send[0].type == M.MAV_MISSION_INVALID_PARAM1 and [e.how for e in step.events] == ["refused"]
    assert [it.z for it in s.items()[1:]] == [21.0, 12.0]  # new item 1, old item 2, no item 3


def test_a_do_jump_must_land_inside_the_mission():
    s = MissionServer(sysid=1, home=HOME)
    for target, result in (
        (0, M.MAV_MISSION_ERROR),
        (1, M.MAV_MISSION_ACCEPTED),
        (2, M.MAV_MISSION_ACCEPTED),
        (3, M.MAV_MISSION_ERROR),
    ):
        jump = M.MAVLink_mission_item_int_message(1, 1, 2, 0, M.MAV_CMD_DO_JUMP, 0, 1, target, 1, 0, 0, 0, 0, 0, 0)
        assert upload(s, [item(0), item(1), jump]).send[0].type == result, target


def test_resent_last_item_after_a_lost_final_ack_gets_the_ack_again():
    s = MissionServer(sysid=1, home=HOME)
    upload(s, [item(0), item(1)], now=5.0)
    again = s.handle(wire(item(1)), 5.5)
    assert again.send[0].get_type() == "MISSION_ACK" and again.send[0].type == M.MAV_MISSION_ACCEPTED
    assert again.events == []


# -- whole transfers over a fake lossy link ------------------------------------------


@dataclass
class FakeLink:
    """Carries real MAVLink bytes with drops, duplicates and random delays (reordering)."""

    rng: random.Random
    loss: float
    dup: float
    max_delay: float
    queue: list = field(default_factory=list)

    def put(self, now: float, data: bytes, to: str) -> None:
        if self.rng.random() < self.loss:
            return
        for _ in range(2 if self.rng.random() < self.dup else 1):
            self.queue.append((now + self.rng.uniform(0.0, self.max_delay), self.rng.random(), to, data))

    def due(self, now: float) -> list[tuple[str, bytes]]:
        ready = sorted(q for q in self.queue if q[0] <= now)
        self.queue = [q for q in self.queue if q[0] > now]
        return [(to, data) for _, _, to, data in ready]


class GcsUploader:
    """A minimal, independent GCS upload client, retrying like mavsdk (0.5 s × 5)."""

    def __init__(self, items: list, retry: float = 0.5, retries: int = 5) -> None:
        self.items, self.retry, self.retries = items, retry, retries
        self.left = retries
        self.result: int | None = None
        self.last_sent = None
        self.last = -1e9

    def _send(self, msg, now: float) -> list:
        self.last_sent, self.last = msg, now
        return [msg]

    def start(self, now: float) -> list:
        return self._send(M.MAVLink_mission_count_message(1, 1, len(self.items), 0), now)

    def on(self, msg, now: float) -> list:
        if self.result is not None:
            return []
        if msg.get_type() == "MISSION_REQUEST_INT" and msg.seq < len(self.items):
            self.left = self.retries  # progress: the retry budget starts again
            return self._send(self.items[msg.seq], now)
        if msg.get_type() == "MISSION_ACK":
            self.result = msg.type
        return []

    def tick(self, now: float) -> list:
        if self.result is None and now - self.last >= self.retry:
            self.left -= 1
            if self.left < 0:
                self.result = -1  # the GCS gives up
                return []
            return self._send(self.last_sent, now)
        return []


def run_upload(seed: int, loss: float, dup: float, n: int) -> tuple[GcsUploader, MissionServer]:
    rng = random.Random(seed)
    link = FakeLink(rng, loss, dup, max_delay=0.3)
    server = MissionServer(sysid=1)
    gcs = GcsUploader([item(i) for i in range(n)])
    gcs_enc, veh_enc = Encoder(255, 190), Encoder(1, 1)
    gcs_rx, veh_rx = make_parser(None), make_parser(None)
    now = 0.0
    for m in gcs.start(now):
        link.put(now, gcs_enc.encode(m), "veh")
    while gcs.result is None and now < 120.0:
        now += 0.05
        for to, data in link.due(now):
            for msg in (veh_rx if to == "veh" else gcs_rx).parse_buffer(data) or []:
                if to == "veh":
                    for r in server.handle(msg, now).send:
                        link.put(now, veh_enc.encode(r), "gcs")
                else:
                    for r in gcs.on(msg, now):
                        link.put(now, gcs_enc.encode(r), "veh")
        for r in server.tick(now).send:
            link.put(now, veh_enc.encode(r), "gcs")
        for r in gcs.tick(now):
            link.put(now, gcs_enc.encode(r), "veh")
    return gcs, server


@settings(max_examples=40, deadline=None, derandomize=True)
@given(seed=st.integers(0, 10_000), loss=st.floats(0.0, 0.3), dup=st.floats(0.0, 0.3), n=st.integers(1, 25))
def test_upload_over_lossy_link_ends_with_identical_list_or_a_clean_failure(seed, loss, dup, n):
    gcs, server = run_upload(seed, loss, dup, n)
    assert gcs.result is not None, "transfer hung"
    assert not server.busy or gcs.result != M.MAV_MISSION_ACCEPTED
    if gcs.result == M.MAV_MISSION_ACCEPTED:
        got = server.items()
        assert [it.seq for it in got] == list(range(n))
        assert [(it.x, it.y, it.z) for it in got[1:]] == [(m.x, m.y, m.z) for m in gcs.items[1:]]


def test_moderate_loss_still_uploads():
    results = [run_upload(seed, 0.2, 0.2, 15)[0].result for seed in range(20)]
    assert results.count(M.MAV_MISSION_ACCEPTED) >= 18


def test_a_fresh_vehicle_holds_home_only_and_a_partial_write_can_replace_it():
    s = MissionServer(sysid=1, home=HOME)
    (count,) = s.handle(wire(M.MAVLink_mission_request_list_message(1, 1, 0)), 0.0).send
    assert count.count == 1  # as ArduPilot once it has a position: home is seq 0 even with no mission
    s.handle(wire(M.MAVLink_mission_write_partial_list_message(1, 1, 0, 0, 0)), 0.0)
    step = s.handle(wire(item(0)), 0.0)
    assert step.send[0].type == M.MAV_MISSION_ACCEPTED and s.count() == 1


def test_a_fence_without_a_polygon_over_one_with_a_polygon_reads_back_empty_once():
    # measured on 4.7 SITL (AC_PolyFence_loader): stored, "Fence Indexed OK", but MISSION_COUNT 0
    # until the next fence upload
    s = MissionServer(sysid=1, home=HOME)
    circle = M.MAVLink_mission_item_int_message(
        1, 1, 0, 3, M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, 0, 1, 50, 0, 0, 0, 435650000, 14740000, 0, 1
    )
    assert upload(s, [vertex(i) for i in range(3)], mtype=1).send[0].type == M.MAV_MISSION_ACCEPTED
    assert upload(s, [circle], mtype=1).send[0].type == M.MAV_MISSION_ACCEPTED
    (count,) = s.handle(wire(M.MAVLink_mission_request_list_message(1, 1, 1)), 0.0).send
    assert count.count == 0
    upload(s, [circle], mtype=1)
    assert s.count(1) == 1 and s.items(1)[0].command == M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION
