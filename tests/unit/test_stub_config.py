"""The stub's inputs: layering, link URLs, mission files, fault scenarios, signing keys,
kinematics — and clear errors for bad input."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from sitl_stub import faults as F
from sitl_stub.fleet import StubFleet, parse_signing_key
from sitl_stub.kinematics import Position, horizontal_distance, offset, step_towards
from sitl_stub.missionfile import load_vehicles, parse_vehicles
from sitl_stub.transport import parse_link
from sitl_stub.vehicle import VehicleSpec

REPO = Path(__file__).resolve().parents[2]
PAPER = REPO / "missions" / "examples" / "paper.yaml"


def test_sitl_stub_imports_none_of_gcs_missions_vehicles():
    code = (
        "import sys, sitl_stub, sitl_stub.cli, sitl_stub.fleet, sitl_stub.peer, sitl_stub.missionfile\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('gcs', 'missions', 'vehicles', 'textual', 'mavsdk'))\n"
        "print(bad)\n"
        "sys.exit(1 if bad else 0)\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, timeout=60)
    assert r.returncode == 0, r.stdout + r.stderr


def test_link_urls_and_the_role_the_stub_takes():
    assert parse_link("udpin://127.0.0.1:14550").stub_role == "send"
    assert parse_link("udpout://127.0.0.1:14550").stub_role == "bind"
    assert parse_link("tcp://127.0.0.1:5760").stub_role == "tcp-server"
    assert parse_link("udp://:14540").scheme == "udpin"
    six = parse_link("udpout://[::1]:14551")
    assert (six.host, six.port) == ("::1", 14551)
    for bad in ("serial:///dev/ttyUSB0", "udpin://127.0.0.1:x", "udpin://127.0.0.1:0", "14550", "udpin://h:70000"):
        with pytest.raises(F.StubConfigError):
            parse_link(bad)


def test_paper_mission_vehicles_and_start_points():
    specs = {s.name: s for s in load_vehicles(PAPER)}
    assert {n: (s.kind, s.sysid) for n, s in specs.items()} == {
        "a": ("copter", 1),
        "b": ("copter", 2),
        "c": ("rover", 3),
        "d": ("rover", 4),
    }
    assert specs["a"].lat == pytest.approx(43.5650) and specs["a"].lon == pytest.approx(1.4740)
    assert specs["c"].link == "udpin://127.0.0.1:14550" and specs["c"].speed == 4.0
    assert specs["a"].component_map() == {"cam_ir": 100, "cam_eo": 101}
    assert specs["c"].component_map() == {"marker": 25, "theodolite": 26}


def test_start_point_is_metres_east_north_of_origin():
    data = {
        "origin": {"lat": 43.0, "lon": 1.0, "alt": 200},
        "map": {"points": {"p": [300, 400]}},
        "vehicles": {
            "v": {
                "kind": "rover",
                "sysid": 9,
                "link": "udpin://127.0.0.1:14550",
                "start": "p",
                "payloads": {"marker": 42},
            }
        },
    }
    (spec,) = parse_vehicles(data)
    d = horizontal_distance(Position(lat=43.0, lon=1.0), Position(lat=spec.lat, lon=spec.lon))
    assert d == pytest.approx(500.0, abs=0.01) and spec.alt == 200.0
    assert spec.component_map() == {"marker": 42}


@pytest.mark.parametrize(
    ("patch", "message"),
    [
        ({"origin": None}, "origin"),
        ({"vehicles": {}}, "vehicles"),
        ({"vehicles": {"v": {"kind": "boat", "sysid": 1}}}, "vehicles.v.kind"),
        ({"vehicles": {"v": {"kind": "rover", "sysid": 0}}}, "vehicles.v.sysid"),
        ({"vehicles": {"v": {"kind": "rover", "sysid": 1, "start": "nowhere"}}}, "unknown point 'nowhere'"),
        ({"vehicles": {"v": {"kind": "rover", "sysid": 1, "speed": "fast"}}}, "vehicles.v.speed"),
        ({"vehicles": {"v": {"kind": "rover", "sysid": 1, "payloads": {"cam": 1}}}}, "component id"),
        ({"vehicles": {"v": {"kind": "rover", "sysid": 1}, "w": {"kind": "rover", "sysid": 1}}}, "share sysid 1"),
    ],
)
def test_bad_mission_files_name_the_key(patch, message):
    data = {"origin": {"lat": 43.0, "lon": 1.0}, "vehicles": {"v": {"kind": "rover", "sysid": 1}}, **patch}
    with pytest.raises(F.StubConfigError, match=message):
        parse_vehicles(data, "m.yaml")


def test_unreadable_or_invalid_yaml_files(tmp_path):
    with pytest.raises(F.StubConfigError, match="cannot read"):
        load_vehicles(tmp_path / "none.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("vehicles: [unclosed\n")
    with pytest.raises(F.StubConfigError, match="not valid YAML"):
        load_vehicles(bad)
    with pytest.raises(F.StubConfigError, match="not valid YAML"):
        F.load_scenario(bad)


def test_fault_scenarios_parse_and_reject_bad_entries():
    got = F.parse_scenario(
        {
            "faults": [
                {"at": 5, "vehicle": "c", "kind": "payload_failure", "service": "marker", "mode": "silent"},
                {"at": 1, "kind": "packet_loss", "rate": 0.1},
            ]
        }
    )
    assert [g.at for g in got] == [1.0, 5.0] and got[0].vehicle is None
    assert got[1].fault == F.PayloadFailure(service="marker", mode="silent")
    battery = F.parse_scenario(
        {"faults": [{"kind": "battery_unreported"}, {"at": 2, "kind": "battery_charge", "level": 30}]}
    )
    assert [g.fault for g in battery] == [F.BatteryUnreported(on=True), F.BatteryCharge(level=30)]
    for entry, msg in (
        ({"kind": "meteor"}, "unknown kind"),
        ({"kind": "packet_loss", "rate": 2}, "rate"),
        ({"kind": "slow", "speed": 1}, "no field"),
        ({"kind": "slow"}, "factor"),
        ({"kind": "reboot", "at": -1}, "at must be"),
        ({"kind": "payload_failure", "mode": "smoke"}, "mode"),
        ({"kind": "battery_charge", "level": 120}, "level must be in"),
        ({"kind": "battery_unreported", "on": "yes"}, "on must be true or false"),
    ):
        with pytest.raises(F.StubConfigError, match=msg):
            F.parse_scenario({"faults": [entry]})
    with pytest.raises(F.StubConfigError, match="'faults' list"):
        F.parse_scenario({"fault": []})
    spec = VehicleSpec(kind="rover", sysid=3, lat=0.0, lon=0.0, name="c")
    with pytest.raises(F.StubConfigError, match="no vehicle named 'x'"):
        StubFleet([spec], link="udpin://127.0.0.1:9", faults=[F.ScheduledFault(at=0, vehicle="x", fault=F.Reboot())])


def test_signing_keys(tmp_path):
    key = bytes(range(32))
    assert parse_signing_key(key.hex()) == key
    (tmp_path / "k.hex").write_text(key.hex() + "\n")
    (tmp_path / "k.bin").write_bytes(key)
    assert parse_signing_key(str(tmp_path / "k.hex")) == key == parse_signing_key(tmp_path / "k.bin")
    with pytest.raises(F.StubConfigError) as err:
        parse_signing_key("hunter2")
    assert "hunter2" not in str(err.value)


def test_step_towards_lands_exactly_and_can_stop_short():
    a = Position(lat=43.0, lon=1.0, alt=0.0)
    lat, lon = offset(43.0, 1.0, 30.0, 40.0)
    b = Position(lat=lat, lon=lon, alt=10.0)
    m = step_towards(a, b, dt=1.0, speed=10.0, climb_rate=2.0, sink_rate=1.0)
    assert horizontal_distance(a, m.position) == pytest.approx(10.0, abs=1e-3) and m.position.alt == 2.0
    assert not m.arrived and m.heading == pytest.approx(36.87, abs=0.01)
    m = step_towards(a, b, dt=10.0, speed=10.0, climb_rate=2.0, sink_rate=1.0)
    assert m.arrived and (m.position.lat, m.position.lon, m.position.alt) == (b.lat, b.lon, 10.0)
    m = step_towards(a, b, dt=100.0, speed=10.0, climb_rate=2.0, sink_rate=1.0, stop_short_m=5.0)
    assert horizontal_distance(m.position, b) == pytest.approx(5.0, abs=1e-3)


def test_payload_failures_are_checked_against_the_vehicles_payloads_up_front():
    specs = [
        VehicleSpec(kind="copter", sysid=1, lat=0.0, lon=0.0, services=("cam_ir",)),
        VehicleSpec(kind="rover", sysid=2, lat=0.0, lon=0.0, services=("marker",)),
    ]
    every = F.ScheduledFault(at=1, vehicle=None, fault=F.PayloadFailure(service="cam_ir"))
    fleet = StubFleet(specs, link="udpin://127.0.0.1:9", faults=[every])
    assert fleet._targets(None, every.fault) == [1]  # 'all' means those that have it
    with pytest.raises(F.StubConfigError, match="no payload 'cam_ir'"):
        StubFleet(
            specs,
            link="udpin://127.0.0.1:9",
            faults=[F.ScheduledFault(at=1, vehicle=2, fault=F.PayloadFailure(service="cam_ir"))],
        )
    with pytest.raises(F.StubConfigError, match="no payload 'lidar'"):
        fleet.inject(None, F.PayloadFailure(service="lidar"))
    fleet.inject(None, F.PayloadFailure(mode="silent"))  # every payload of every vehicle
    assert fleet.state(2).payload_modes == {"marker": "silent"}


def test_boot_time_is_a_fleet_a_vehicle_and_a_command_line_setting():
    from sitl_stub.cli import build_parser, make_fleet

    args = build_parser().parse_args(["--vehicle", "copter:3", "--link", "udpout://127.0.0.1:0", "--boot-time", "2"])
    fleet = make_fleet(args)
    assert fleet.vehicles[3].parts.clock.boot_time == 2.0
    default = make_fleet(build_parser().parse_args(["--vehicle", "rover:4", "--link", "udpout://127.0.0.1:0"]))
    assert default.vehicles[4].parts.clock.boot_time == 0.5
    spec = VehicleSpec(kind="copter", sysid=5, lat=1.0, lon=1.0, boot_time=0.0)
    assert StubFleet([spec], link="udpout://127.0.0.1:0", boot_time=3.0).vehicles[5].parts.clock.boot_time == 0.0
    with pytest.raises(F.StubConfigError):
        StubFleet([VehicleSpec(kind="copter", sysid=5, lat=1.0, lon=1.0)], link="udpout://127.0.0.1:0", boot_time=-1)
    with pytest.raises(F.StubConfigError):
        VehicleSpec(kind="copter", sysid=5, lat=1.0, lon=1.0, boot_time=float("nan"))
