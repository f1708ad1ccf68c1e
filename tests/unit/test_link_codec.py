"""Codec, MAVLink 2 signing keys (never shown), tlog recording, URL parsing and the vehicle registry."""

from __future__ import annotations

import hashlib
import logging

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from vehicles.firmware import ARDUPILOT
from vehicles.link.codec import Decoder, Encoder
from vehicles.link.errors import BadLinkURL, SigningKeyError
from vehicles.link.link import Link
from vehicles.link.registry import Registry, mode_name
from vehicles.link.signing import SigningKey, load_signing_key
from vehicles.link.tlog import TlogWriter
from vehicles.link.transport import parse_url

HEX = "a1" * 32


def hb(
    enc: Encoder,
    *,
    mav_type=mavlink.MAV_TYPE_QUADROTOR,
    autopilot=mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
    mode=0,
    armed=False,
):
    base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
    return enc.encode(mavlink.MAVLink_heartbeat_message(mav_type, autopilot, base, mode, 3, 3))


def test_signing_key_sources_and_it_never_shows(tmp_path, caplog):
    assert load_signing_key(environ={}) is None
    key = load_signing_key(environ={"ELAIA_SIGNING_KEY": HEX})
    assert key.secret == bytes.fromhex(HEX)
    passphrase = load_signing_key(environ={"ELAIA_SIGNING_KEY": "correct horse"})
    assert passphrase.secret == hashlib.sha256(b"correct horse").digest()
    path = tmp_path / "key"
    path.write_text(HEX + "\n")
    assert load_signing_key(path, environ={"ELAIA_SIGNING_KEY": "other"}) == key  # the file wins
    link = Link(lambda r: None, signing_key=key, heartbeat_interval=None)
    with caplog.at_level(logging.DEBUG):
        logging.getLogger("elaia").debug("link %r key %s %r", link, key, key)
    for text in (repr(key), str(key), repr(link), caplog.text):
        assert HEX not in text and "a1a1" not in text and "correct horse" not in text
    with pytest.raises(TypeError):
        __import__("pickle").dumps(key)
    with pytest.raises(SigningKeyError) as info:
        load_signing_key(tmp_path / "missing")
    assert "missing" in str(info.value)
    with pytest.raises(SigningKeyError):
        SigningKey.parse("   ")


def test_signed_frames_pass_only_with_the_same_key():
    key = SigningKey.parse(HEX)
    signed = hb(Encoder(sysid=1, compid=1, key=key, wall_time=1.7e9))
    assert len(signed) == len(hb(Encoder(sysid=1, compid=1))) + 13  # the 13-byte signature
    assert [m.get_type() for m in Decoder(key=key, wall_time=1.7e9).feed(signed)] == ["HEARTBEAT"]
    wrong = Decoder(key=SigningKey.parse("b2" * 32), wall_time=1.7e9)
    assert wrong.feed(signed) == [] and wrong.stats.bad == 1
    strict = Decoder(key=key, wall_time=1.7e9)
    assert strict.feed(hb(Encoder(sysid=1, compid=1))) == []  # unsigned refused once signing is on
    lenient = Decoder(key=key, allow_unsigned=True, wall_time=1.7e9)
    assert len(lenient.feed(hb(Encoder(sysid=1, compid=1)))) == 1
    replay = Decoder(key=key, wall_time=1.7e9)
    assert len(replay.feed(signed)) == 1 and replay.feed(signed) == []  # a replayed frame is refused


def test_tlog_is_readable_by_pymavlink(tmp_path):
    path = tmp_path / "flight.tlog"
    log = TlogWriter(path)
    enc = Encoder(sysid=1, compid=1)
    for i in range(5):
        log.write(hb(enc, mode=i), 1.7e9 + i)
    log.close()
    reader = mavutil.mavlink_connection(str(path))
    modes, stamps = [], []
    while (m := reader.recv_match(type="HEARTBEAT")) is not None:
        modes.append(m.custom_mode)
        stamps.append(m._timestamp)
    assert modes == [0, 1, 2, 3, 4] and stamps == pytest.approx([1.7e9 + i for i in range(5)])


@pytest.mark.parametrize(
    ("url", "expected"),
    [
        ("udpin://127.0.0.1:14550", ("udpin", "127.0.0.1", 14550)),
        ("udpout://[::1]:14551", ("udpout", "::1", 14551)),
        ("tcp://127.0.0.1:5760", ("tcp", "127.0.0.1", 5760)),
    ],
)
def test_link_urls(url, expected):
    u = parse_url(url)
    assert (u.scheme, u.host, u.port) == expected and str(u) == url
    pymavlink_form = url.replace("://", ":")  # udpin:127.0.0.1:14550, as pymavlink and MAVProxy write it
    assert parse_url(pymavlink_form) == u


def test_pymavlink_serial_and_tcpin_forms():
    assert str(parse_url("/dev/ttyUSB0,57600")) == "serial:///dev/ttyUSB0:57600"
    assert str(parse_url("serial:/dev/ttyACM0:921600")) == "serial:///dev/ttyACM0:921600"
    assert str(parse_url("tcpin:0.0.0.0:5760")) == "tcpin://0.0.0.0:5760"


def test_serial_and_bad_urls():
    u = parse_url("serial:///dev/ttyUSB0:57600")
    assert (u.device, u.baud) == ("/dev/ttyUSB0", 57600)
    for bad in (
        "udp://127.0.0.1:1",
        "udpin://127.0.0.1",
        "tcp://:5760",
        "serial:///dev/ttyS0",
        "udpin://h:99999",
        "127.0.0.1:14550",
        "udp:127.0.0.1:14550",
        "tcp:127.0.0.1",
    ):
        with pytest.raises(BadLinkURL):
            parse_url(bad)


def test_registry_builds_vehicles_from_heartbeats_and_telemetry():
    reg, dec = Registry(), Decoder()
    copter, rover, camera, gcs = (
        Encoder(sysid=1, compid=1),
        Encoder(sysid=3, compid=1),
        Encoder(sysid=1, compid=100),
        Encoder(sysid=200, compid=190),
    )

    def feed(frame, now):
        return [ev for m in dec.feed(frame) for ev in reg.receive(m, now)]

    assert (
        feed(
            camera.encode(
                mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_CAMERA, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 4, 3)
            ),
            0.0,
        )
        == []
    )
    assert reg.get(1) is None  # a payload alone is no vehicle
    assert feed(hb(gcs, mav_type=mavlink.MAV_TYPE_GCS, autopilot=mavlink.MAV_AUTOPILOT_INVALID), 0.0) == []
    (appeared,) = feed(hb(copter, mode=4), 1.0)
    assert appeared.state.kind == "copter" and appeared.state.mode == "GUIDED"
    feed(hb(rover, mav_type=mavlink.MAV_TYPE_GROUND_ROVER, mode=10, armed=True), 1.0)
    r = reg.get(3)
    assert (r.kind, r.mode, r.armed, r.autopilot_name) == ("rover", "AUTO", True, "ARDUPILOTMEGA")
    (changed,) = feed(hb(copter, mode=3, armed=True), 2.0)
    assert changed.before.mode == "GUIDED" and changed.state.mode == "AUTO"
    feed(
        copter.encode(
            mavlink.MAVLink_global_position_int_message(0, 435650000, 14740000, 151000, 20500, 0, 0, 0, 65535)
        ),
        2.5,
    )
    feed(copter.encode(mavlink.MAVLink_sys_status_message(7, 7, 5, 0, 12600, -1, 80, 0, 0, 0, 0, 0, 0)), 2.5)
    feed(copter.encode(mavlink.MAVLink_mission_current_message(4, 9, 0, 0)), 2.6)
    feed(
        camera.encode(
            mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_CAMERA, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 4, 3)
        ),
        2.7,
    )
    s = reg.get(1)
    assert (s.position.lat, s.position.relative_alt, s.position.heading) == (43.565, 20.5, None)
    assert (s.battery.voltage, s.battery.current, s.battery.remaining) == (12.6, None, 80)
    assert s.sensors_healthy is False  # sensor 2 enabled but unhealthy
    assert (s.current_seq, s.mission_total) == (4, 9)
    assert s.component(100).mav_type == mavlink.MAV_TYPE_CAMERA and s.heartbeat_age(5.0) == 3.0
    assert [v.sysid for v in reg.vehicles()] == [1, 3]


def test_mode_tables():
    assert mode_name("copter", mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 6) == "RTL"
    assert mode_name("rover", mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 4) == "HOLD"
    # PX4 packs main and sub mode in the top bytes (50593792: AUTO.LOITER, as a booted SITL vehicle says)
    assert mode_name("copter", mavlink.MAV_AUTOPILOT_PX4, 50593792) == "AUTO.LOITER"
    assert mode_name("copter", mavlink.MAV_AUTOPILOT_PX4, 6) == "MODE(0.0)"
    assert mode_name("copter", mavlink.MAV_AUTOPILOT_GENERIC, 6) == "MODE(6)"
    assert ARDUPILOT.mode_number("copter", "brake") == 17 and ARDUPILOT.mode_number("rover", "takeoff") is None
