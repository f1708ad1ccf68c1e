"""The `areas:` section (polygons to survey, their holes, whether rovers may drive them), a vehicle's
`sensors:` (a footprint, or optics as QGC's camera calculator takes them) and a task's `survey:`."""

from __future__ import annotations

from typing import Any

from missions.loader.places import local
from missions.loader.reader import MAX_ENTRIES, Reader, join, show, type_name
from missions.model import Area, Footprint, Origin, Survey
from missions.survey import area_problems, footprint_from_optics

AREA_KEYS = {"polygon", "holes", "ground", "degrees"}
SURVEY_KEYS = {"area", "service", "overlap", "angle", "pieces", "turnaround"}
MAX_HOLES = 100  # holes of one area (each is checked against every other)
MAX_AREAS = 100
OPTICS = ("sensor_width", "sensor_height", "focal_length", "image_width", "image_height", "altitude")


def read_areas(rd: Reader, raw: Any, origin: Origin) -> dict[str, Area]:
    """Each area: `polygon` and `holes` as [east, north] metres (or [lat, lon] with `degrees: true`)."""
    out: dict[str, Area] = {}
    d = rd.mapping(raw, "areas", "a mapping of area name -> {polygon, holes, ground}")
    if not rd.sized(d, "areas", MAX_AREAS, "areas"):
        return out
    for name, araw in d.items():
        p = f"areas.{name}"
        a = rd.mapping(araw, p, "{polygon: [[east, north], ...], holes: [...], ground: true|false}")
        rd.keys(a, AREA_KEYS, p)
        degrees = _flag(rd, a, "degrees", p)
        ground = _flag(rd, a, "ground", p)
        if "polygon" not in a and a:
            rd.err(p, "missing required key 'polygon' ([[east, north], ...] metres)")
            continue
        shell = _ring(rd, a.get("polygon"), f"{p}.polygon", origin, degrees)
        holes_raw = a.get("holes") or []
        if not isinstance(holes_raw, list):
            rd.err(f"{p}.holes", f"expected a list of rings, got {type_name(holes_raw)}")
            holes_raw = []
        elif not rd.sized(holes_raw, f"{p}.holes", MAX_HOLES, "holes"):
            holes_raw = []
        holes = [_ring(rd, h, join(f"{p}.holes", i), origin, degrees) for i, h in enumerate(holes_raw)]
        if shell is None or any(h is None for h in holes):
            continue
        rings = [h for h in holes if h is not None]
        wrong = area_problems(shell, rings)
        for key, message in wrong:
            rd.err(f"{p}.{key}", message)
        if not wrong:
            out[str(name)] = Area(name=str(name), polygon=shell, holes=tuple(rings), ground=ground)
    return out


def _flag(rd: Reader, a: dict[str, Any], key: str, path: str) -> bool:
    x = a.get(key, False)
    if not isinstance(x, bool):
        rd.err(f"{path}.{key}", f"expected true or false, got {show(x)}")
        return False
    return x


def _ring(rd: Reader, raw: Any, path: str, origin: Origin, degrees: bool) -> tuple[tuple[float, float], ...] | None:
    if not isinstance(raw, list) or len(raw) < 3:
        got = len(raw) if isinstance(raw, list) else f"{type_name(raw)} {show(raw)}"
        rd.err(path, f"expected a ring of at least 3 vertices [[east, north], ...], got {got}")
        return None
    if not rd.sized(raw, path, MAX_ENTRIES, "vertices"):
        return None
    out = []
    most = rd.limits.offset_m
    for j, xy in enumerate(raw):
        q = join(path, j)
        if not isinstance(xy, list) or len(xy) != 2:
            what = "[lat, lon] in degrees" if degrees else "[east, north] in metres"
            rd.err(q, f"expected {what}, got {type_name(xy)} {show(xy)}")
            return None
        if degrees:
            lat = rd.number(xy[0], join(q, 0), minimum=-90, maximum=90, unit=" degrees (latitude)")
            lon = rd.number(xy[1], join(q, 1), minimum=-180, maximum=180, unit=" degrees (longitude)")
            xy_m = local(origin, lat, lon) if lat is not None and lon is not None else None
        else:
            x = rd.number(xy[0], join(q, 0), minimum=-most, maximum=most, unit=" m (east of origin)")
            y = rd.number(xy[1], join(q, 1), minimum=-most, maximum=most, unit=" m (north of origin)")
            xy_m = (x, y) if x is not None and y is not None else None
        if xy_m is None:
            return None
        out.append(xy_m)
    return tuple(out)


def read_sensors(rd: Reader, raw: Any, path: str) -> dict[str, Footprint]:
    """service -> {footprint: [across, along]} or {sensor_width, sensor_height, focal_length (mm),
    image_width, image_height (px), altitude (m), landscape}."""
    out = {}
    for service, sraw in rd.mapping(raw, path, "a mapping of service -> {footprint: [across, along]}").items():
        p = f"{path}.{service}"
        s = rd.mapping(sraw, p, "{footprint: [across, along]} or the camera's optics")
        rd.keys(s, {"footprint", "landscape", *OPTICS}, p)
        if "footprint" in s:
            fp = s["footprint"]
            if not isinstance(fp, list) or len(fp) != 2:
                rd.err(f"{p}.footprint", f"expected [across, along] in metres, got {show(fp)}")
                continue
            across = rd.number(fp[0], join(f"{p}.footprint", 0), positive=True, maximum=rd.limits.offset_m, unit=" m")
            along = rd.number(fp[1], join(f"{p}.footprint", 1), positive=True, maximum=rd.limits.offset_m, unit=" m")
            if across and along:
                out[str(service)] = Footprint(across=across, along=along)
            continue
        missing = [k for k in OPTICS if k not in s]
        if missing:
            rd.err(p, f"expected 'footprint: [across, along]' or the optics; missing {', '.join(missing)}")
            continue
        optics = {k: rd.number(s[k], f"{p}.{k}", positive=True, maximum=1e6) for k in OPTICS}
        landscape = _flag(rd, {"landscape": s.get("landscape", True)}, "landscape", p)
        if all(v is not None for v in optics.values()):
            o = {k: float(v or 0.0) for k, v in optics.items()}
            out[str(service)] = footprint_from_optics(
                sensor_width=o["sensor_width"],
                sensor_height=o["sensor_height"],
                focal_length=o["focal_length"],
                image_width=round(o["image_width"]),
                image_height=round(o["image_height"]),
                altitude=o["altitude"],
                landscape=landscape,
            )
    return out


def read_survey(rd: Reader, raw: Any, path: str, areas: dict[str, Any]) -> Survey | None:
    """A task's `survey: {area, service, overlap: {side, front}, angle, pieces, turnaround}`."""
    s = rd.mapping(raw, path, "{area, service, overlap: {side, front}, angle}")
    rd.keys(s, SURVEY_KEYS, path)
    for key in ("area", "service"):
        if key not in s and s:
            rd.err(path, f"missing required key '{key}'")
    area = rd.text(s.get("area"), f"{path}.area") if "area" in s else None
    if area is not None and area not in areas:
        rd.err(f"{path}.area", f"unknown area '{area}'; areas has {', '.join(map(str, areas)) or 'none'}")
        area = None
    service = rd.text(s.get("service"), f"{path}.service") if "service" in s else None
    overlap = rd.mapping(s.get("overlap"), f"{path}.overlap", "{side: 0.2, front: 0.3}")
    rd.keys(overlap, {"side", "front"}, f"{path}.overlap")
    side = rd.number(overlap.get("side", 0.2), f"{path}.overlap.side", minimum=0, maximum=0.95)
    front = rd.number(overlap.get("front", 0.3), f"{path}.overlap.front", minimum=0, maximum=0.95)
    angle = rd.number(s.get("angle", 0.0), f"{path}.angle", minimum=-360, maximum=360, unit=" degrees")
    pieces = rd.number(s["pieces"], f"{path}.pieces", integer=True, minimum=1, maximum=60) if "pieces" in s else None
    turn = rd.number(s.get("turnaround", 10.0), f"{path}.turnaround", minimum=0, maximum=1000, unit=" m")
    if area is None or service is None or side is None or front is None or angle is None or turn is None:
        return None
    if "pieces" in s and pieces is None:
        return None
    return Survey(
        area=area,
        service=service,
        side=side,
        front=front,
        angle=angle,
        turnaround=turn,
        pieces=int(pieces) if pieces is not None else None,
    )
