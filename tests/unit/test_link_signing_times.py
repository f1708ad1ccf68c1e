"""Signing timestamps under attack (issue 24, 9): a frame stamped a day ahead is refused, not followed, and
the stream table outlives a restart (saved at least once a minute and on exit), so a restarted GCS refuses
the replays it refused before."""

from __future__ import annotations

import asyncio
import contextlib
import json

import pytest
from test_link_signing import KEY, T0, Clock, heartbeat

from vehicles.link import SigningKeyError, SigningState
from vehicles.link.codec import Decoder, Encoder
from vehicles.link.signing import Rejection, timestamp_of
from vehicles.link.signing_report import signing_problem
from vehicles.link.signing_times import kept_times, load_times, save_times

DAY = 86_400.0


def signed_at(wall: float, mode: int = 0, sysid: int = 1) -> bytes:
    """A heartbeat signed with the fleet's key, stamped at `wall`."""
    return Encoder(sysid=sysid, compid=1, signing=SigningState(KEY, wall_clock=Clock(wall))).encode(heartbeat(mode))


def test_a_frame_stamped_a_day_ahead_is_refused_and_moves_no_clock():
    clock = Clock()
    gcs = SigningState(KEY, wall_clock=clock)
    decoder = Decoder(signing=gcs)
    before = gcs.now()
    assert decoder.feed(signed_at(T0 + DAY, mode=9), datagram=True) == []  # before: accepted, our clock a day on
    assert gcs.rejections(1)[Rejection.AHEAD].frames == 1
    assert gcs.now() == before and gcs.streams() == 0
    assert "more than a minute ahead" in str(signing_problem(gcs, 1))
    # the vehicle's own frames, on the real day, still pass; one 50 s ahead (a clock a little fast) too
    assert [m.custom_mode for m in decoder.feed(signed_at(T0 + 1, mode=3), datagram=True)] == [3]
    assert len(decoder.feed(signed_at(T0 + 50, mode=4), datagram=True)) == 1


def test_a_restarted_gcs_refuses_the_replays_it_refused_before(tmp_path):
    clock = Clock()
    old, new = signed_at(T0 - 30, mode=1), signed_at(T0, mode=2)
    first = SigningState(KEY, wall_clock=clock)
    assert len(Decoder(signing=first).feed(old, datagram=True)) == 1
    assert len(Decoder(signing=first).feed(new, datagram=True)) == 1
    path = tmp_path / "run.journal.sqlite.signing.json"
    save_times(first, path)
    clock.t += 47.0  # the GCS restarts 47 s later: `old` is 77 s old, `new` 47 s
    restarted = SigningState(KEY, wall_clock=clock)
    fresh = SigningState(KEY, wall_clock=clock)  # what a restart without the saved table knows
    assert len(Decoder(signing=fresh).feed(new, datagram=True)) == 1  # a replay taken as a new stream
    assert load_times(restarted, path) == 0
    decoder = Decoder(signing=restarted)
    assert decoder.feed(new, datagram=True) == [] and decoder.feed(old, datagram=True) == []
    assert restarted.rejections(1)[Rejection.REPLAY].frames == 2
    assert len(decoder.feed(signed_at(clock.t, mode=5), datagram=True)) == 1  # the vehicle itself carries on


def test_saved_timestamps_ahead_of_the_clock_are_dropped_and_a_bad_file_is_named(tmp_path):
    path = tmp_path / "times.json"
    ahead = timestamp_of(T0 + DAY)
    path.write_text(json.dumps({"timestamp": ahead, "streams": [[0, 1, 1, ahead], [0, 2, 1, timestamp_of(T0)]]}))
    state = SigningState(KEY, wall_clock=Clock())
    assert load_times(state, path) == 2  # a forged day-ahead clock saved by an older GCS is not carried on
    assert state.now() == timestamp_of(T0) and state.times()[1] == {(0, 2, 1): timestamp_of(T0)}
    for bad in ("{", '{"timestamp": -1, "streams": []}', '{"timestamp": 1, "streams": [[0, 300, 1, 5]]}', "[]"):
        path.write_text(bad)
        with pytest.raises(SigningKeyError, match=r"signing timestamps .* not readable"):
            load_times(SigningState(KEY, wall_clock=Clock()), path)


async def test_the_timestamps_are_saved_while_the_run_goes_on_and_on_exit(tmp_path):
    path = tmp_path / "times.json"
    clock = Clock()
    state = SigningState(KEY, wall_clock=clock)
    decoder = Decoder(signing=state)
    async with kept_times(state, path, every=0.05):
        decoder.feed(signed_at(T0, mode=1), datagram=True)
        for _ in range(200):  # generous: the saver runs every 50 ms
            await asyncio.sleep(0.05)
            if path.exists() and json.loads(path.read_text())["streams"]:
                break
        assert json.loads(path.read_text())["streams"] == [[0, 1, 1, timestamp_of(T0)]]
        decoder.feed(signed_at(T0 + 1, mode=2), datagram=True)
    assert json.loads(path.read_text())["streams"] == [[0, 1, 1, timestamp_of(T0 + 1)]]  # saved on exit


async def test_the_run_s_links_restore_and_keep_the_timestamps_beside_its_journal(tmp_path):
    from gcs.commands.run import signing_times_path
    from gcs.links import open_fleet_links
    from missions import load_mission
    from tests.conftest import EXAMPLES
    from tests.harness import free_port

    port = free_port()
    path = tmp_path / "paper.yaml"
    path.write_text((EXAMPLES / "paper.yaml").read_text().replace("14550", str(port)).replace("14560", str(port)))
    times = tmp_path / "j.sqlite.signing.json"
    assert signing_times_path(type("Args", (), {"journal": str(tmp_path / "j.sqlite"), "file": "x"})()) == str(times)
    saved = timestamp_of(T0)
    times.write_text(json.dumps({"timestamp": saved, "streams": [[0, 1, 1, saved]]}))
    async with contextlib.AsyncExitStack() as stack:
        links = await open_fleet_links(stack, load_mission(path), signing_key=KEY, signing_times=str(times))
        signing = next(iter(links.values())).signing
        assert signing.times()[1] == {(0, 1, 1): saved}  # restored before any frame is checked
        signing.next_timestamp()
    body = json.loads(times.read_text())  # saved when the run's links close
    assert body["streams"] == [[0, 1, 1, saved]] and body["timestamp"] > saved
