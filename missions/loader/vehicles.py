"""The `vehicles:` section: kind, MAVLink system id and link, start, speed, services, colours, consumables,
their own geofence and rally points, firmware."""

from __future__ import annotations

import re
from typing import Any

from elaia.link_strings import FORMS, canonical_link
from missions.loader.areas import read_sensors
from missions.loader.places import read_geofence, read_rally
from missions.loader.reader import Reader, show, type_name
from missions.loader.suggest import did_you_mean
from missions.model import Colour, Map, Origin, Vehicle

KINDS = ("copter", "rover")
VEHICLE_KEYS = {
    "kind",
    "sysid",
    "link",
    "start",
    "speed",
    "services",
    "colours",
    "consumables",
    "payloads",
    "altitude",
    "geofence",
    "rally",
    "firmware",
    "sensors",
}
FIRMWARES = ("ardupilot", "px4")  # a vehicle's `firmware:`; else it is known from its HEARTBEAT
LINK_SCHEMES = ("udpin", "udpout", "tcp", "tcpin", "serial")  # what vehicles.link opens (transport.parse_url)
_PORT = re.compile(r"[0-9]{1,6}")


def link_problem(text: Any) -> str | None:
    """What is wrong with a vehicle's link (pymavlink's form or the URL form), or None; the rules of
    vehicles.link.transport.parse_url (which the loader may not import), and a port within 1..65535."""
    if not isinstance(text, str):
        return f"expected a link ({FORMS}), got {type_name(text)} {show(text)}"
    url = canonical_link(text)
    scheme, sep, rest = url.partition("://")
    if text.strip().startswith(("udp:", "udpbcast:")):  # pymavlink: udp: listens, udpbcast: broadcasts
        return f"{show(text)}: say udpin: (this GCS listens) or udpout: (it sends to HOST:PORT)"
    if not sep or scheme not in LINK_SCHEMES:
        return f"expected a link ({FORMS}), got {show(text)}"
    if scheme == "serial":
        device, _, baud = rest.rpartition(":")
        if not device or not _PORT.fullmatch(baud) or int(baud) == 0:
            return f"expected DEVICE,BAUD or serial://DEVICE:BAUD, e.g. /dev/ttyUSB0,57600, got {show(text)}"
        return None
    if rest.startswith("["):  # [IPv6]:PORT
        host, close, port = rest[1:].partition("]")
        sep = ":" if close and port.startswith(":") else ""
        port = port[1:]
    else:
        host, sep, port = rest.rpartition(":")
    if not sep or not host or any(c.isspace() or c in "/?#@[]" for c in host):
        return f"expected {scheme}:HOST:PORT or {scheme}://HOST:PORT, got {show(text)}"
    if not _PORT.fullmatch(port):
        return f"the port must be a number within 1..65535, got {show(port)} in {show(text)}"
    if not 1 <= int(port) <= 65535:
        return f"the port must be within 1..65535, got {int(port)} in {show(text)}"
    return None


def read_vehicles(rd: Reader, raw: Any, mmap: Map, origin: Origin) -> dict[str, Vehicle]:
    """The `vehicles:` section; a vehicle with a wrong kind, sysid, link, start or speed is left out."""
    out: dict[str, Vehicle] = {}
    d = rd.mapping(raw, "vehicles")
    if isinstance(raw, dict) and not d:
        rd.err("vehicles", "at least one vehicle is needed")
    seen_sysid: dict[tuple[str, int], str] = {}
    for name, vraw in d.items():
        p = f"vehicles.{name}"
        v = rd.mapping(vraw, p)
        rd.keys(v, VEHICLE_KEYS, p)
        kind = v.get("kind")
        if kind not in KINDS:
            rd.err(f"{p}.kind", f"expected one of {', '.join(KINDS)}, got {show(kind)}{did_you_mean(str(kind), KINDS)}")
        sysid = rd.number(v.get("sysid"), f"{p}.sysid", integer=True)
        if sysid is not None and not 1 <= sysid <= 254:
            rd.err(f"{p}.sysid", f"a MAVLink system id is within 1..254, got {sysid}")
        link = v.get("link", "udpin://127.0.0.1:14550")
        bad_link = link_problem(link)
        link = canonical_link(link) if isinstance(link, str) else link  # one form: links alike are one link
        if bad_link:
            rd.err(f"{p}.link", bad_link)
        elif sysid is not None:
            other = seen_sysid.get((link, int(sysid)))
            if other:
                rd.err(f"{p}.sysid", f"sysid {sysid} is already used by vehicle '{other}' on link {link}")
            seen_sysid[(link, int(sysid))] = str(name)
        start = rd.point_ref(v.get("start"), f"{p}.start", mmap.points) if "start" in v else None
        if "start" not in v:
            rd.err(p, "missing required key 'start' (a point of map.points)")
        speed = rd.number(
            v.get("speed", 5.0),
            f"{p}.speed",
            positive=True,
            minimum=rd.limits.speed_min,
            maximum=rd.limits.speed_max,
            unit=" m/s",
        )
        services = rd.units(v.get("services"), f"{p}.services", integer=True)
        if not services:
            rd.err(f"{p}.services", "a vehicle needs at least one service, e.g. {fly: 1}")
        colours = _colours(rd, v.get("colours"), f"{p}.colours", services)
        consumables = rd.units(v.get("consumables"), f"{p}.consumables", integer=False, allow_zero=True)
        altitude = (
            rd.number(
                v["altitude"],
                f"{p}.altitude",
                positive=True,
                maximum=rd.limits.altitude_max,
                unit=" m above home",
            )
            if v.get("altitude") is not None
            else None
        )
        # a vehicle's own geofence or rally points replace the mission's ([] for none)
        fence = read_geofence(rd, v["geofence"], f"{p}.geofence", origin, mmap) if "geofence" in v else None
        rally = read_rally(rd, v["rally"], f"{p}.rally", origin, mmap) if "rally" in v else None
        firmware = _firmware(rd, v.get("firmware"), f"{p}.firmware")
        sensors = read_sensors(rd, v.get("sensors"), f"{p}.sensors")
        if kind in KINDS and sysid is not None and not bad_link and start and speed:
            out[str(name)] = Vehicle(
                name=str(name),
                kind=kind,
                sysid=int(sysid),
                link=link,
                start=start,
                speed=speed,
                services=services,
                colours=tuple(colours),
                consumables=consumables,
                altitude=altitude,
                geofence=fence,
                rally=rally,
                firmware=firmware,
                sensors=sensors,
            )
    return out


def _colours(rd: Reader, raw: Any, path: str, services: dict[str, int]) -> list[Colour]:
    """A vehicle's colours (internal usage constraints): a capacity over some or all of its services."""
    colours = []
    for cname, craw in rd.mapping(raw, path).items():
        cp = f"{path}.{cname}"
        c = rd.mapping(craw, cp)
        rd.keys(c, {"capacity", "uses"}, cp)
        cap = rd.number(c.get("capacity"), f"{cp}.capacity", integer=True, minimum=0, maximum=rd.limits.units)
        uses_raw = c.get("uses", "all")
        uses: tuple[str, ...] | None = None
        if uses_raw != "all":
            uses = tuple(rd.name_list(uses_raw, f"{cp}.uses"))
            for i, s in enumerate(uses):
                if s not in services:
                    rd.err(
                        f"{cp}.uses[{i}]",
                        f"'{s}' is not one of this vehicle's services ({', '.join(services)})",
                    )
        if cap is not None:
            colours.append(Colour(name=str(cname), capacity=int(cap), uses=uses))
    return colours


def _firmware(rd: Reader, raw: Any, path: str) -> str | None:
    """A vehicle's `firmware:` in lower case; None when it is not set (known from the HEARTBEAT) or wrong."""
    if raw is None:
        return None
    if str(raw).lower() not in FIRMWARES:
        rd.err(
            path,
            f"expected one of {', '.join(FIRMWARES)}, got {show(raw)}{did_you_mean(str(raw).lower(), FIRMWARES)}",
        )
        return None
    return str(raw).lower()
