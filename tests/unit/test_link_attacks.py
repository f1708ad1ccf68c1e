"""The link under the attacks of issue 24: a lost final ACK answered by an error, a release retried after
its ACK was lost (pair tests: the stub's ArduPilot vehicle over a seeded lossy link, no sockets)."""

from __future__ import annotations

import sys
from pathlib import Path

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from vehicles.firmware import ARDUPILOT, holds
from vehicles.link import mission as proto
from vehicles.link.peers import STRANGERS_KEPT, Peers
from vehicles.link.protocol import Done

sys.path.insert(0, str(Path(__file__).parent))
from test_link_pairs import TARGET, LossyNet, StubPeer, fleet_link, make_items, outcome, run_pair


def is_release(msg) -> bool:
    return msg.get_type() == "COMMAND_LONG" and msg.command == mavlink.MAV_CMD_DO_SET_MISSION_CURRENT


async def test_a_release_whose_ack_was_lost_is_not_resent_to_a_vehicle_that_moved_on():
    # The command gets through, its ACK is lost, the vehicle reaches the next item: re-sending the release
    # would rewind it (rovers 11 -> 10 at 30 % loss). MISSION_CURRENT shows it went past: done, nothing resent.
    rover = StubPeer(sysid=4, kind="rover")
    orig, releases, watching = rover.receive, [], []

    def lose_the_ack_and_move_on(msg, now):
        out = orig(msg, now)
        if is_release(msg) and watching:
            releases.append(msg.param1)
            if len(releases) == 1:
                rover.sim.parts.mission.set_current(7, [])  # the vehicle moved on from 5 before the retry
                return [m for m in out if m.get_type() != "COMMAND_ACK"]
        return out

    rover.receive = lose_the_ack_and_move_on
    async with fleet_link([rover]) as link:
        await link.vehicles.wait(4, timeout=20)
        await link.mission.upload(4, make_items(12))
        await link.mission.set_current(4, 3)
        await link.vehicles.wait_until(lambda: link.registry.get(4).current_seq == 3, timeout=20)
        watching.append(True)
        await link.mission.jump(4, 5)
        assert releases == [5.0]  # sent once: the retry saw MISSION_CURRENT at 7
        assert rover.sim.current_seq == 7  # not rewound to 5


def ardurover_after_a_lost_accept(vehicle: StubPeer, last: int):
    """The sequence ArduRover SITL showed at 30 % loss: it stores the list ("Flight plan received"), its
    ACCEPTED is lost, and the copy of the last item that follows draws MAV_MISSION_ERROR (no upload runs)."""
    orig, seen = vehicle.receive, []

    def receive(msg, now):
        if msg.get_type() == "MISSION_ITEM_INT" and msg.seq == last:
            seen.append(now)
            if len(seen) > 1:
                return [mavlink.MAVLink_mission_ack_message(255, 190, mavlink.MAV_MISSION_ERROR, 0)]
            return [m for m in orig(msg, now) if m.get_type() != "MISSION_ACK"]
        return orig(msg, now)

    vehicle.receive = receive
    return seen


def test_an_error_ack_after_the_last_item_is_settled_by_reading_back():
    for seed in range(6):
        vehicle, items = StubPeer(kind="rover"), make_items(13)
        copies = ardurover_after_a_lost_accept(vehicle, last=12)
        net = LossyNet(seed, dup=0.2, max_delay=0.03)
        done = outcome(run_pair(proto.Upload(items, target=TARGET, firmware=ARDUPILOT), vehicle, net)[0])
        assert isinstance(done, Done), done  # before: "rejected the mission at item 12: MAV_MISSION_ERROR"
        assert done.value.confirmed_by_download and len(copies) >= 2
        assert holds(ARDUPILOT, items, vehicle.stored())


def test_an_error_ack_for_a_last_item_the_vehicle_did_not_store_is_still_a_rejection():
    vehicle, items = StubPeer(kind="rover"), make_items(6)
    orig = vehicle.receive

    def refuse_last(msg, now):
        if msg.get_type() == "MISSION_ITEM_INT" and msg.seq == 5:
            return [mavlink.MAVLink_mission_ack_message(255, 190, mavlink.MAV_MISSION_ERROR, 0)]
        return orig(msg, now)

    vehicle.receive = refuse_last
    failed = outcome(run_pair(proto.Upload(items, target=TARGET, firmware=ARDUPILOT), vehicle, LossyNet(7))[0])
    assert not isinstance(failed, Done)
    assert failed.result == "MAV_MISSION_ERROR" and "rejected the mission at item 5" in failed.message
    assert len(vehicle.stored()) != len(items)  # the read-back showed the list is not on board


def beat():
    """A rover's heartbeat (the sysid it claims is given to `admit` beside it)."""
    return mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_GROUND_ROVER, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 3, 3
    )


def test_sysids_not_served_are_kept_in_a_bounded_table_until_the_operator_accepts_one():
    peers = Peers(clock=lambda: 0.0, publish=lambda ev: None, serve={1})
    assert peers.admit(beat(), 1, ("127.0.0.1", 1), 0.0)
    for sysid in range(2, 255):
        assert not peers.admit(beat(), sysid, ("127.0.0.1", 9), 0.0)
    assert len(peers.strangers()) == STRANGERS_KEPT and peers.strangers_dropped == 253
    assert peers.bound() == {1: ("127.0.0.1", 1)} and peers.addresses == (("127.0.0.1", 1),)
    peers.accept(7)  # the operator: sysid 7 is one of ours after all
    assert 7 not in {s.sysid for s in peers.strangers()}
    assert peers.admit(beat(), 7, ("127.0.0.1", 9), 1.0) and peers.address(7) == ("127.0.0.1", 9)


def test_an_address_the_operator_refused_is_ignored_without_raising_the_conflict_again():
    peers = Peers(clock=lambda: 0.0, publish=lambda ev: None)
    impostor, real = ("127.0.0.1", 5), ("127.0.0.1", 6)
    peers.admit(beat(), 1, impostor, 0.0)  # first come: bound
    assert not peers.admit(beat(), 1, real, 0.1)
    assert [c.claimant for c in peers.conflicts()] == [real]
    peers.accept(1, real)  # the operator names the real one
    assert peers.address(1) == real and peers.conflicts() == ()
    assert not peers.admit(beat(), 1, impostor, 0.2)  # still ignored...
    assert peers.conflicts() == ()  # ...and no new conflict to resolve
    assert peers.admit(beat(), 1, real, 0.3)
