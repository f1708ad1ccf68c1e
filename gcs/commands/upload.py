"""Plan (or take the saved plan of --plan), project and upload every vehicle's mission items, then read them
back to verify."""

from __future__ import annotations

import argparse
import asyncio
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from gcs.arguments import add_link_argument, add_plan_argument, add_signing_argument, add_solver_arguments

if TYPE_CHECKING:
    from vehicles.items import MissionItem
    from vehicles.link import ProtocolTimeouts


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", help="mission.yaml")
    add_plan_argument(p)
    p.add_argument(
        "--dry-run",
        action="store_true",
        help="print each vehicle's items; open no link (with --plan: exactly the items an upload sends)",
    )
    p.add_argument("--vehicle", action="append", metavar="NAME", help="only this vehicle (repeatable)")
    p.add_argument(
        "--wait", type=float, default=10.0, metavar="S", help="wall seconds to wait for each heartbeat (default 10)"
    )
    p.add_argument(
        "--ack-timeout",
        type=float,
        default=None,
        metavar="S",
        help="protocol ack timeout in wall seconds (default 1.5)",
    )
    p.add_argument("--retries", type=int, default=None, help="protocol retries (default 5)")
    add_signing_argument(p)
    add_link_argument(p)
    p.add_argument("--tlog", metavar="DIR", help="record a .tlog per link in DIR (made if missing)")
    p.add_argument(
        "--json",
        action="store_true",
        help="print the results (with --dry-run: the items) as JSON on stdout, no progress bars",
    )
    add_solver_arguments(p)


def run(args: argparse.Namespace) -> int:
    from gcs.fleetplan import prepare
    from gcs.links import telemetry_warnings
    from gcs.planning import plan_or_solve
    from gcs.signing import signing_key_from
    from gcs.upload import ProgressBars, upload_fleet

    mission, schedule = plan_or_solve(args)
    fleet = prepare(mission, schedule)
    names = args.vehicle or list(mission.vehicles)
    for n in names:
        if n not in mission.vehicles:
            print(f"gcs: no vehicle {n!r} in {args.file}; it has {', '.join(mission.vehicles)}")
            return 2
    for text in telemetry_warnings(mission, signed=signing_key_from(args) is not None):
        print(f"gcs upload: warning: {text}", file=sys.stderr)
    if args.dry_run:
        _print_dry_run(mission, fleet, names, as_json=args.json)
        return 0
    if args.tlog:
        try:
            Path(args.tlog).mkdir(parents=True, exist_ok=True)
        except OSError as e:
            print(f"gcs upload: cannot make --tlog {args.tlog}: {e.strerror}", file=sys.stderr)
            return 2
    results = asyncio.run(
        upload_fleet(
            mission,
            fleet.items,
            vehicles=names,
            wait=args.wait,
            timeouts=_timeouts(args),
            signing_key=signing_key_from(args),
            tlog_dir=args.tlog,
            progress=None if args.json else ProgressBars(names),
            fence=fleet.fence,
            rally=fleet.rally,
        )
    )
    if args.json:
        print(json.dumps([_result_json(r) for r in results], indent=2))
    else:
        print(format_results(results))
    return 0 if all(r.ok for r in results) else 1


def _timeouts(args: argparse.Namespace) -> ProtocolTimeouts | None:
    from vehicles.link import ProtocolTimeouts

    kw = {}
    if args.ack_timeout is not None:
        kw["ack_timeout"] = args.ack_timeout
    if args.retries is not None:
        kw["retries"] = args.retries
    return ProtocolTimeouts(**kw) if kw else None


def _print_dry_run(mission, fleet, names: list[str], *, as_json: bool) -> None:
    """The items each vehicle would be sent (with its fence and rally points), as text or JSON."""
    from gcs.itemtable import format_items

    if as_json:
        out = [
            {
                "vehicle": n,
                "sysid": mission.vehicles[n].sysid,
                "kind": mission.vehicles[n].kind,
                "link": mission.vehicles[n].link,
                "items": [item_json(it) for it in fleet.items[n]],
                "fence": [item_json(it) for it in fleet.fence.get(n, ())],
                "rally": [item_json(it) for it in fleet.rally.get(n, ())],
            }
            for n in names
        ]
        print(json.dumps(out, indent=2))
        return
    for n in names:
        print(f"# {n} (sysid {mission.vehicles[n].sysid}, {mission.vehicles[n].kind}, {mission.vehicles[n].link})")
        print(format_items(fleet.items[n]))
        for what, more in (("geofence", fleet.fence.get(n)), ("rally points", fleet.rally.get(n))):
            if more:
                print(f"  {what} (mission type {more[0].mission_type}):")
                print(format_items(more))
        print()


def _result_json(r) -> dict:
    keys = ("vehicle", "sysid", "link", "items", "seconds", "verified", "ok", "error", "fence", "rally")
    out = {k: getattr(r, k) for k in keys}
    fs = r.failsafe
    out["failsafe"] = None if fs is None else {"line": fs.line, "warning": fs.warning, "params": fs.params}
    return out


def item_json(it: MissionItem) -> dict:
    """One item as `--dry-run --json` prints it: the plan's values (null = not set), before any firmware's wire rules."""
    return {
        "seq": it.seq,
        "command": it.command_name.removeprefix("MAV_CMD_"),
        "frame": it.frame,
        "params": [it.param1, it.param2, it.param3, it.param4],
        "x": it.x,
        "y": it.y,
        "z": it.z,
        "serves": it.ref,
    }


def format_results(results) -> str:
    """The result table; fence and rally columns only when some vehicle has them."""
    extra = any(r.fence or r.rally for r in results)
    rows = [("vehicle", "sysid", "items", *(("fence", "rally") if extra else ()), "time", "verified")]
    for r in results:
        counts = (str(r.fence), str(r.rally)) if extra else ()
        rows.append(
            (
                r.vehicle,
                str(r.sysid),
                str(r.items),
                *counts,
                f"{r.seconds:.2f} s" if r.seconds is not None else "-",
                "yes" if r.verified else "NO",
            )
        )
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)).rstrip() for row in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    for r in results:
        if r.error:
            lines.append(f"{r.vehicle}: {r.error}")
    for r in results:  # the pre-flight check: what each vehicle does if this GCS is lost
        if r.failsafe is not None:
            lines.append(("warning: " if r.failsafe.warning else "") + r.failsafe.line)
    return "\n".join(lines)
