"""Write the plan net and the team plan as files for other tools: PNML (PIPE2 and other Petri-net tools), DOT (Graphviz),
SVG pictures (the plan timeline and the team plan, for reports and reviews), and each vehicle's MAVLink items
as `.waypoints` (QGC WPL 110: Mission Planner, MAVProxy; with its fence and rally points in the
`.fence.waypoints` and `.rally.waypoints` files MAVProxy's `fence load` and `rally load` take) or `.plan`
(QGroundControl), one file per vehicle, its items as the vehicle's firmware takes them.

Add a format by adding a writer to FORMATS.
"""

from __future__ import annotations

import argparse
import re
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

from elaia.errors import ElaiaError
from gcs.arguments import add_plan_arguments

if TYPE_CHECKING:
    from missions.model import Mission
    from missions.net.hierarchy import TeamPlan
    from missions.net.petri import PlanNet
    from missions.schedule import Schedule
    from vehicles.items import MissionItem


class ExportError(ElaiaError):
    title = "export failed"


@dataclass(frozen=True, kw_only=True)
class ExportInput:
    """Everything a writer may need; `stem` is the file name stem (the mission name, made file-safe)."""

    mission: Mission
    schedule: Schedule
    net: PlanNet
    plan: TeamPlan
    stem: str


Writer = Callable[[ExportInput, Path], list[Path]]  # writes into the directory, returns the files written


def write_pnml(x: ExportInput, out: Path) -> list[Path]:
    from missions.net.pnml import to_pnml

    path = out / f"{x.stem}.pnml"
    path.write_text(to_pnml(x.net), encoding="utf-8")
    return [path]


def write_dot(x: ExportInput, out: Path) -> list[Path]:
    from missions.net.dot import hierarchy_dot, net_dot

    net_path, tree_path = out / f"{x.stem}.net.dot", out / f"{x.stem}.hierarchy.dot"
    net_path.write_text(net_dot(x.net), encoding="utf-8")
    tree_path.write_text(hierarchy_dot(x.plan), encoding="utf-8")
    return [net_path, tree_path]


def write_svg(x: ExportInput, out: Path) -> list[Path]:
    from gcs.pictures import hierarchy_svg, timeline_svg
    from gcs.views.plan_tree import from_team_plan

    timeline, tree = out / f"{x.stem}.timeline.svg", out / f"{x.stem}.hierarchy.svg"
    timeline.write_text(timeline_svg(x.mission, x.schedule), encoding="utf-8")
    tree.write_text(hierarchy_svg(from_team_plan(x.plan), title=f"team plan of {x.mission.name}"), encoding="utf-8")
    return [timeline, tree]


def autopilot_of(x: ExportInput, vehicle: str) -> int:
    """The MAV_AUTOPILOT of a vehicle's firmware as its file states it (ArduPilot where it does not)."""
    from vehicles.firmware import BY_NAME

    return BY_NAME[x.mission.vehicles[vehicle].firmware or "ardupilot"]


def _as_taken(x: ExportInput, vehicle: str, items: tuple[MissionItem, ...]) -> tuple[MissionItem, ...]:
    """Items as the vehicle's firmware takes them (ArduPilot: 0, not NaN, where it refuses NaN)."""
    from vehicles.firmware import firmware_of

    fw = firmware_of(autopilot_of(x, vehicle))
    return tuple(fw.on_wire(it) for it in items)


def write_wpl(x: ExportInput, out: Path) -> list[Path]:
    """One QGC WPL 110 `.waypoints` file per vehicle (Mission Planner, MAVProxy `wp load`), and its fence
    and rally points where it has them (MAVProxy `fence load`, `rally load`)."""
    from vehicles.fence_items import fence_items, rally_items
    from vehicles.files.wpl import write_wpl as write_wpl_file
    from vehicles.from_plan import fleet_items

    items = fleet_items(x.net, x.mission, x.schedule)
    written = []
    for name in x.mission.vehicles:
        written.append(write_wpl_file(out / f"{x.stem}.{name}.waypoints", _as_taken(x, name, items[name])))
        for what, extra in (
            ("fence", fence_items(x.mission.fence_of(name))),
            ("rally", rally_items(x.mission.rally_of(name))),
        ):
            if extra:
                # autocontinue 0, as QGroundControl sends fence and rally items and both firmwares keep them
                kept = tuple(replace(it, autocontinue=0) for it in _as_taken(x, name, extra))
                written.append(write_wpl_file(out / f"{x.stem}.{name}.{what}.waypoints", kept))
    return written


def write_qgc_plan(x: ExportInput, out: Path) -> list[Path]:
    """One QGroundControl `.plan` file per vehicle, with its firmware and vehicle type, its planned home and
    speed (hoverSpeed for a copter), its geofence and rally points; its survey runs as QGC survey items."""
    from gcs.survey_export import qgc_surveys
    from vehicles.files.qgc_plan import PlanFile, write_plan
    from vehicles.from_plan import fleet_items
    from vehicles.kinds import kind_of

    items = fleet_items(x.net, x.mission, x.schedule)
    written = []
    for name, v in x.mission.vehicles.items():
        taken = _as_taken(x, name, items[name])
        plan = PlanFile.from_mission_items(
            taken,
            vehicle_type=kind_of(v.kind).mav_type,
            firmware_type=autopilot_of(x, name),
            speed=v.speed,
            geofence=x.mission.fence_of(name),
            rally=x.mission.rally_of(name),
            surveys=qgc_surveys(x.mission, x.schedule, name, taken),
        )
        written.append(write_plan(out / f"{x.stem}.{name}.plan", plan))
    return written


FORMATS: dict[str, Writer] = {
    "pnml": write_pnml,
    "dot": write_dot,
    "svg": write_svg,
    "wpl": write_wpl,
    "qgc-plan": write_qgc_plan,
}


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_plan_arguments(p)
    p.add_argument("--format", required=True, choices=sorted(FORMATS), help="file format")
    p.add_argument("--out", required=True, metavar="DIR", help="directory to write into (created if missing)")


def run(args: argparse.Namespace) -> int:
    from gcs.planning import load_plan, plan_net
    from missions.net.hierarchy import team_plan

    mission, schedule = load_plan(args)
    net = plan_net(args, mission, schedule)
    x = ExportInput(
        mission=mission,
        schedule=schedule,
        net=net,
        plan=team_plan(net),
        stem=re.sub(r"[^A-Za-z0-9_.-]+", "_", mission.name) or "mission",
    )
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        written = FORMATS[args.format](x, out)
    except OSError as e:
        raise ExportError(f"{out}: {e.strerror or e}") from None
    for path in written:
        print(path)
    return 0
