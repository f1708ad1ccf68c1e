"""Reads the vehicles of a mission YAML file, independently of the GCS's own loader.

Only `origin`, `map.points` and `vehicles` are read; everything else is the GCS's business.
A vehicle starts at its `start` point, converted from metres east/north of `origin`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from sitl_stub.faults import StubConfigError
from sitl_stub.firmware import FIRMWARES
from sitl_stub.kinematics import offset
from sitl_stub.vehicle import KINDS, VehicleSpec


def _number(v: Any, where: str) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise StubConfigError(f"{where}: expected a number, got {v!r}")
    return float(v)


def parse_vehicles(data: Any, source: str = "mission") -> tuple[VehicleSpec, ...]:
    """Vehicle specs from the parsed YAML of a mission file."""
    if not isinstance(data, dict):
        raise StubConfigError(f"{source}: expected a mapping at the top level")
    origin = data.get("origin")
    if not isinstance(origin, dict):
        raise StubConfigError(f"{source}: origin: expected a mapping {{lat, lon, alt}}")
    lat0 = _number(origin.get("lat"), f"{source}: origin.lat")
    lon0 = _number(origin.get("lon"), f"{source}: origin.lon")
    alt0 = _number(origin.get("alt", 0), f"{source}: origin.alt")
    points = (data.get("map") or {}).get("points") or {}
    if not isinstance(points, dict):
        raise StubConfigError(f"{source}: map.points: expected a mapping name -> [east_m, north_m]")
    vehicles = data.get("vehicles")
    if not isinstance(vehicles, dict) or not vehicles:
        raise StubConfigError(f"{source}: vehicles: expected a non-empty mapping")
    specs = []
    for name, v in vehicles.items():
        where = f"{source}: vehicles.{name}"
        if not isinstance(v, dict):
            raise StubConfigError(f"{where}: expected a mapping")
        kind = v.get("kind")
        if kind not in KINDS:
            raise StubConfigError(f"{where}.kind: expected copter or rover, got {kind!r}")
        sysid = v.get("sysid")
        if isinstance(sysid, bool) or not isinstance(sysid, int) or not 1 <= sysid <= 255:
            raise StubConfigError(f"{where}.sysid: expected an integer 1..255, got {sysid!r}")
        link = v.get("link")
        if link is not None and not isinstance(link, str):
            raise StubConfigError(f"{where}.link: expected a URL string, got {link!r}")
        east = north = 0.0
        start = v.get("start")
        if start is not None:
            if start not in points:
                raise StubConfigError(
                    f"{where}.start: unknown point {start!r} (map.points has {', '.join(map(str, points)) or 'none'})"
                )
            p = points[start]
            if not isinstance(p, list | tuple) or len(p) != 2:
                raise StubConfigError(f"{source}: map.points.{start}: expected [east_m, north_m]")
            east = _number(p[0], f"{source}: map.points.{start}[0]")
            north = _number(p[1], f"{source}: map.points.{start}[1]")
        lat, lon = offset(lat0, lon0, east, north)
        speed = v.get("speed")
        if speed is not None:
            speed = _number(speed, f"{where}.speed")
        services = v.get("services") or {}
        if not isinstance(services, dict | list):
            raise StubConfigError(f"{where}.services: expected a mapping or a list")
        firmware = str(v.get("firmware") or "ardupilot").lower()
        if firmware not in FIRMWARES:
            raise StubConfigError(f"{where}.firmware: expected {' or '.join(FIRMWARES)}, got {firmware!r}")
        payloads = v.get("payloads")
        if payloads is not None and not isinstance(payloads, dict):
            raise StubConfigError(f"{where}.payloads: expected a mapping service -> component id")
        try:
            specs.append(
                VehicleSpec(
                    kind=kind,
                    sysid=sysid,
                    lat=lat,
                    lon=lon,
                    alt=alt0,
                    speed=speed,
                    name=str(name),
                    services=tuple(services),
                    payloads=payloads,
                    link=link,
                    firmware=firmware,
                )
            )
        except StubConfigError as exc:
            raise StubConfigError(f"{where}: {exc}") from None
    seen: dict[tuple[str | None, int], str] = {}
    for s in specs:
        key = (s.link, s.sysid)
        if key in seen:
            raise StubConfigError(f"{source}: vehicles {seen[key]} and {s.name} share sysid {s.sysid} on the same link")
        seen[key] = s.name or ""
    return tuple(specs)


def load_vehicles(path: str | Path) -> tuple[VehicleSpec, ...]:
    """Read a mission YAML file and return the vehicles it lists."""
    p = Path(path)
    try:
        data = yaml.safe_load(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise StubConfigError(f"{p}: cannot read: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        raise StubConfigError(f"{p}: not valid YAML: {exc}") from None
    return parse_vehicles(data, str(p))
