"""Make a mission file from another tool's mission: `gcs import FILE.plan|FILE.waypoints [--out mission.yaml]`.

A QGroundControl `.plan` or a Mission Planner / MAVProxy `.waypoints` (QGC WPL 110; its `.fence.waypoints` and
`.rally.waypoints` beside it are read too) becomes a route for one vehicle that `gcs plan`, `gcs upload` and
`gcs run` take: each waypoint a task at a map point, after the one before, timed from the vehicle's speed; a QGC
Survey as the waypoints QGC stored for it; home as the origin; the geofence and rally points carried over.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

NAME = "import"  # the command's name (`import` is a Python keyword, so the module is import_)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", metavar="FILE", help="a QGroundControl .plan or a QGC WPL 110 .waypoints file")
    p.add_argument("--out", metavar="MISSION.yaml", help="write the mission file here (default: print it)")
    p.add_argument("--vehicle", default="v", help="the vehicle's name in the mission file (default: v)")
    p.add_argument("--kind", choices=("copter", "rover"), help="default: from the file (vehicleType, a take-off)")
    p.add_argument("--sysid", type=int, default=1, help="the vehicle's MAVLink system id (default: 1)")
    p.add_argument(
        "--link", default=None, help="the vehicle's link, e.g. tcp:127.0.0.1:5760 (default: udpin:0.0.0.0:14550)"
    )
    p.add_argument(
        "--speed", type=float, help="m/s (default: the file's DO_CHANGE_SPEED, the .plan's hover/cruise speed, else 5)"
    )
    p.add_argument("--fence", metavar="FILE", help="fence items (.waypoints); default: FILE's .fence.waypoints")
    p.add_argument("--rally", metavar="FILE", help="rally items (.waypoints); default: FILE's .rally.waypoints")


def _read(path: Path) -> str:
    from vehicles.files.errors import ItemsFileError

    try:
        return path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise ItemsFileError(str(path), f"cannot read: {getattr(e, 'strerror', None) or e}") from None


def _wpl_lines(text: str) -> list[int]:
    """The line number of each item of a `.waypoints` text (the header is line 1)."""
    lines = text.splitlines()
    return [n for n, raw in enumerate(lines[1:], start=2) if raw.strip() and not raw.strip().startswith("#")]


def _sibling(path: Path, what: str, given: str | None) -> Path | None:
    if given is not None:
        return Path(given)
    p = path.with_name(f"{path.name.removesuffix('.waypoints')}.{what}.waypoints")
    return p if p.exists() else None


def _source(path: Path, args: argparse.Namespace):
    from gcs.mission_import import MissionImportError, Source, fence_zones, rally_points
    from vehicles.files.qgc_plan import loads_plan
    from vehicles.files.wpl import loads_wpl

    text = _read(path)
    head = text.lstrip()[:16]
    name = path.name.split(".")[0] or "imported"
    if head.startswith("{"):
        plan = loads_plan(text, str(path))
        if plan.home is None:
            raise MissionImportError(f"{path}: mission.plannedHomePosition: a plan needs its home to import")
        firmware = {C_AP: "ardupilot", C_PX4: "px4"}.get(plan.firmware_type)
        return Source(
            name=name,
            source=str(path),
            home=plan.home,
            items=plan.items,
            where=plan.paths,
            vehicle_type=plan.vehicle_type,
            firmware=firmware,
            speed=plan.speed,
            geofence=plan.geofence,
            rally=plan.rally,
            surveys=plan.surveys,
        )
    if head.startswith("QGC WPL"):
        items = loads_wpl(text, str(path))
        if not items:
            raise MissionImportError(f"{path}: no items (line 2 should be home)")
        home = items[0]
        lines = [f"line {n}" for n in _wpl_lines(text)]
        fence_path, rally_path = _sibling(path, "fence", args.fence), _sibling(path, "rally", args.rally)
        fence = fence_zones(loads_wpl(_read(fence_path), str(fence_path)), str(fence_path)) if fence_path else ()
        rally = rally_points(loads_wpl(_read(rally_path), str(rally_path)), home.z) if rally_path else ()
        return Source(
            name=name,
            source=str(path),
            home=(home.x, home.y, home.z),
            items=items[1:],
            where=tuple(lines[1:]),
            firmware="ardupilot",  # the tools that write .waypoints are ArduPilot's
            geofence=fence,
            rally=rally,
        )
    raise MissionImportError(
        f"{path}: line 1: neither a QGroundControl plan (JSON) nor a QGC WPL 110 file, got {head.strip()!r}"
    )


C_AP, C_PX4 = 3, 12  # MAV_AUTOPILOT_ARDUPILOTMEGA, MAV_AUTOPILOT_PX4


def run(args: argparse.Namespace) -> int:
    import yaml

    from elaia.link_strings import canonical_link
    from gcs.mission_import import DEFAULT_LINK, MissionImportError, Options, mission_document
    from missions.errors import MissionFileError
    from missions.loader import link_problem, parse_mission
    from vehicles.files.errors import ItemsFileError

    path = Path(args.file)
    if args.link is not None and (why := link_problem(args.link)):
        print(f"gcs: --link: {why}", file=sys.stderr)
        return 2
    try:
        src = _source(path, args)
        opts = Options(
            vehicle=args.vehicle,
            kind=args.kind,
            sysid=args.sysid,
            link=canonical_link(args.link) if args.link else DEFAULT_LINK,
            speed=args.speed,
        )
        result = mission_document(src, opts)
    except (ItemsFileError, MissionImportError) as e:
        print(f"gcs: {e.title}: {e}", file=sys.stderr)
        return 2
    text = f"# imported by `gcs import` from {path.name}\n" + yaml.safe_dump(
        result.document, sort_keys=False, default_flow_style=None, width=120
    )
    try:
        parse_mission(text, source=args.out or "<imported>")  # what `gcs plan` will read
    except MissionFileError as e:
        print(f"gcs: cannot import: {path}: the mission made of it is refused:\n{e}", file=sys.stderr)
        return 2
    for note in result.notes:
        print(f"gcs import: {note}", file=sys.stderr)
    if args.out is None:
        sys.stdout.write(text)
        return 0
    try:
        Path(args.out).write_text(text, encoding="utf-8")
    except OSError as e:
        print(f"gcs: cannot import: {args.out}: cannot write: {e.strerror or e}", file=sys.stderr)
        return 2
    print(args.out)
    return 0
