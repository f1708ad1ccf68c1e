"""Telemetry profiles: frame sizes from pymavlink, bytes per vehicle and how many fit a link's budget, the rates
asked, and the unasked streams turned off on a profile link (sans-IO: a registry, a clock, a send list)."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from missions.loader.telemetry import TELEMETRY_PROFILES
from vehicles.firmware.base import STREAMS
from vehicles.link.codec import Decoder, Encoder
from vehicles.link.profiles import PROFILES, UnknownProfile, budget, frame_bytes, telemetry_profile
from vehicles.link.registry import Registry
from vehicles.link.streams import OFF_AGAIN, Streams

G = mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT


def test_frame_bytes_are_what_pymavlink_encodes_for_a_full_payload():
    enc = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    # the last field non-zero: MAVLink 2 trims trailing zero bytes, so a full payload is the frame's most
    msg = mavlink.MAVLink_global_position_int_message(1, 2, 3, 4, 5, 6, 7, 8, 9000)
    assert frame_bytes(G) == len(msg.pack(enc)) == 40
    hb = mavlink.MAVLink_heartbeat_message(2, 3, 4, 5, 6, 3)
    assert frame_bytes(mavlink.MAVLINK_MSG_ID_HEARTBEAT) == len(hb.pack(enc)) == 21
    assert frame_bytes(G, signed=True) == 40 + 13


def test_the_mission_file_names_every_profile_there_is():
    assert tuple(PROFILES) == TELEMETRY_PROFILES


@pytest.mark.parametrize("name", ["sik", "low"])
def test_a_budget_says_how_many_vehicles_fit_and_warns_past_them(name):
    p = telemetry_profile(name)
    per = p.vehicle_bytes(STREAMS)
    n = p.fits(STREAMS)
    assert n is not None and n * per <= p.budget < (n + 1) * per
    assert budget(p, n, STREAMS).warning("udpin://127.0.0.1:14550") is None
    text = budget(p, n + 1, STREAMS).warning("udpin://127.0.0.1:14550")
    assert text is not None and f"{n + 1} vehicles" in text and f"({n} vehicles" in text
    assert p.fits(STREAMS, signed=True) <= n  # a signature costs 13 bytes a frame


def test_sik_costs_a_vehicle_less_than_today_and_lan_is_today():
    lan, sik = telemetry_profile("lan"), telemetry_profile("sik")
    assert telemetry_profile(None) is lan and lan.streams(STREAMS) is STREAMS and lan.fits(STREAMS) is None
    # today, full payloads (extensions too): position 4 x 40, SYS_STATUS 55, MISSION_CURRENT 18, GPS_RAW_INT 64,
    # home 0.2 x 72; and what no interval stops: heartbeat 21, STATUSTEXT 66, PARAM_VALUE 0.25 x 37, TIMESYNC 0.1 x 28
    assert lan.vehicle_bytes(STREAMS) == pytest.approx(160 + 55 + 18 + 64 + 0.2 * 72 + 21 + 66 + 0.25 * 37 + 2.8)
    assert sik.vehicle_bytes(STREAMS) < 0.7 * lan.vehicle_bytes(STREAMS)
    assert math.floor(sik.budget / sik.vehicle_bytes(STREAMS)) == sik.fits(STREAMS)


def test_an_unknown_profile_names_the_ones_there_are():
    with pytest.raises(UnknownProfile, match=r"'radio'.*lan, sik, low"):
        telemetry_profile("radio")


def _vehicle(reg: Registry, now: float = 0.0):
    enc, dec = Encoder(sysid=7, compid=1), Decoder()
    hb = mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_GROUND_ROVER, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 4, 3
    )
    for m in dec.feed(enc.encode(hb)):
        reg.receive(m, now)
    return reg.get(7)


def _intervals(sent) -> list[tuple[int, float]]:
    return [
        (int(m.param1), m.param2)
        for m, sysid in sent
        if m.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL and sysid == 7
    ]


def test_a_sik_link_asks_its_rates_and_turns_off_what_it_did_not_ask_for():
    reg, sent, clock = Registry(), [], [0.0]
    streams = Streams(
        send=lambda m, s: sent.append((m, s)), clock=lambda: clock[0], registry=reg, interval=None, profile="sik"
    )
    state = _vehicle(reg)
    streams.ask(state, 0.0)
    assert dict(_intervals(sent)) == {m: 1e6 / hz for m, hz in telemetry_profile("sik").rates.items()}
    sent.clear()
    streams.heard(state, mavlink.MAVLINK_MSG_ID_ATTITUDE, 0.1)
    streams.heard(state, mavlink.MAVLINK_MSG_ID_ATTITUDE, 0.5)  # its command is on the way: not again
    for asked_or_event in (
        G,
        mavlink.MAVLINK_MSG_ID_STATUSTEXT,
        mavlink.MAVLINK_MSG_ID_CAMERA_IMAGE_CAPTURED,
        mavlink.MAVLINK_MSG_ID_COMMAND_ACK,
        mavlink.MAVLINK_MSG_ID_MISSION_ITEM_REACHED,
    ):
        streams.heard(state, asked_or_event, 0.6)
    assert _intervals(sent) == [(mavlink.MAVLINK_MSG_ID_ATTITUDE, -1)]
    streams.heard(state, mavlink.MAVLINK_MSG_ID_ATTITUDE, 0.1 + OFF_AGAIN)  # still heard: the command was lost
    assert _intervals(sent)[1:] == [(mavlink.MAVLINK_MSG_ID_ATTITUDE, -1)] and streams.turned_off == 2


def test_a_lan_link_asks_todays_rates_and_turns_nothing_off():
    reg, sent = Registry(), []
    streams = Streams(send=lambda m, s: sent.append((m, s)), clock=lambda: 0.0, registry=reg, interval=None)
    state = _vehicle(reg)
    streams.ask(state, 0.0)
    streams.heard(state, mavlink.MAVLINK_MSG_ID_ATTITUDE, 0.1)
    assert dict(_intervals(sent)) == {m: 1e6 / hz for m, hz in STREAMS.items()} and streams.turned_off == 0
