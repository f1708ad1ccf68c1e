"""A hostile read-back (issue 24, finding 8): an item no MISSION_ITEM_INT can carry (x = 1e38, NaN) or a
count of 65535 ends the download with a typed link error at once, never a ValueError or 65,535 requests."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from tests.unit.test_link_pairs import TARGET, StubPeer, fleet_link, make_items
from vehicles.link import LinkError, VerifyFailed
from vehicles.link import mission as proto
from vehicles.link.codec import Decoder, Encoder
from vehicles.link.protocol import Failed

VEHICLE = Encoder(sysid=1, compid=1)
_DECODE = Decoder()


def _wire(msg):
    """`msg` as the link decodes it from a vehicle."""
    (out,) = _DECODE.feed(VEHICLE.encode(msg), datagram=True)
    return out


def _legacy_item(seq: int, x: float):
    return mavlink.MAVLink_mission_item_message(
        255, 190, seq, mavlink.MAV_FRAME_GLOBAL, 16, 0, 1, 0, 0, 0, 0, x, 1.47, 20
    )


def _ended(step) -> Failed:
    (ev,) = [e for e in step.events if isinstance(e, Failed)]
    return ev


@pytest.mark.parametrize("x", [1e38, math.nan, math.inf])
def test_an_item_no_mission_item_int_carries_ends_the_download(x):
    op = proto.Download(target=TARGET)
    op.start(0.0)
    op.receive(_wire(mavlink.MAVLink_mission_count_message(255, 190, 3, 0)), 0.1)
    op.receive(_wire(_legacy_item(0, 43.5)), 0.2)
    failed = _ended(op.receive(_wire(_legacy_item(1, x)), 0.3))
    assert op.end.finished and failed.kind == "invalid"
    assert "vehicle 1 sent back item 1" in failed.message and "MISSION_ITEM_INT" in failed.message


def test_a_count_beyond_what_was_uploaded_or_the_bound_fails_at_once():
    op = proto.Download(target=TARGET, expected=10)
    op.start(0.0)
    step = op.receive(_wire(mavlink.MAVLink_mission_count_message(255, 190, 65535, 0)), 0.1)
    failed = _ended(step)
    assert step.send == () and op.end.finished  # not one item asked for
    assert failed.kind == "invalid" and "65535 items" in failed.message and "10 were uploaded" in failed.message
    bounded = proto.Download(target=TARGET)
    bounded.start(0.0)
    failed = _ended(bounded.receive(_wire(mavlink.MAVLink_mission_count_message(255, 190, 65535, 0)), 0.1))
    assert f"at most {proto.READ_BACK_MOST}" in failed.message
    fits = proto.Download(target=TARGET, expected=10)
    fits.start(0.0)
    assert fits.receive(_wire(mavlink.MAVLink_mission_count_message(255, 190, 10, 0)), 0.1).send  # it asks


class Hostile(StubPeer):
    """The stub's vehicle, its read-back changed on the wire: item 2 with `x`, or a count of 65535."""

    def __init__(self, *, x: float | None = None, count: int | None = None) -> None:
        super().__init__()
        self.x, self.count = x, count
        self.requests = 0

    def receive(self, msg, now: float) -> list:
        out = []
        self.requests += msg.get_type() == "MISSION_REQUEST_INT"
        for reply in super().receive(msg, now):
            kind = reply.get_type()
            if kind == "MISSION_COUNT" and self.count is not None:
                reply.count = self.count
            elif kind == "MISSION_ITEM_INT" and reply.seq == 2 and self.x is not None:
                reply = _legacy_item(2, self.x)
            out.append(reply)
        return out


@pytest.mark.parametrize("x", [1e38, math.nan])
async def test_verify_of_an_unrepresentable_item_is_a_link_error(x):
    vehicle = Hostile(x=x)
    items = make_items(5)
    async with fleet_link([vehicle]) as link:
        await link.vehicles.wait(1, timeout=20)
        await link.mission.upload(1, items)
        with pytest.raises(VerifyFailed) as info:
            await link.mission.verify(1, items)
        assert isinstance(info.value, LinkError)
        assert "sent back item 2" in str(info.value)


async def test_verify_of_a_65535_count_fails_without_reading_the_items():
    vehicle = Hostile(count=65535)
    items = make_items(5)
    async with fleet_link([vehicle]) as link:
        await link.vehicles.wait(1, timeout=20)
        await link.mission.upload(1, items)
        with pytest.raises(VerifyFailed, match="65535 items, 5 were uploaded"):
            await link.mission.verify(1, items)
        assert vehicle.requests == 0
        with pytest.raises(VerifyFailed, match=f"at most {proto.READ_BACK_MOST}"):
            await link.mission.download(1)


async def test_gcs_upload_reports_a_bad_read_back_in_words():
    from gcs.upload import _upload_one

    vehicle = Hostile(x=1e38)
    items = make_items(5)
    async with fleet_link([vehicle]) as link:
        result = await _upload_one(link, "a", 1, "udpin://127.0.0.1:1", items, ((), ()), 20.0, None)
    assert not result.verified
    assert result.error.startswith("bad read-back: vehicle 1 sent back item 2 with x = 1e+38")
