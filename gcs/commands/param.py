"""Read, set or compare a vehicle's parameters: gcs param get|set|diff FILE VEHICLE [NAME [VALUE]] (diff: the
vehicle's parameters against a saved .param file, `NAME VALUE` or `NAME,VALUE` lines)."""

from __future__ import annotations

import argparse
import asyncio
import json
import math

from gcs.arguments import add_link_argument, add_signing_argument


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("action", choices=("get", "set", "diff"), help="get NAME, set NAME VALUE, diff PARAMFILE")
    p.add_argument("file", help="mission.yaml (where VEHICLE's link and sysid are)")
    p.add_argument("vehicle", metavar="VEHICLE", help="the vehicle's name in FILE")
    p.add_argument("name", nargs="?", metavar="NAME", help="get/set: the parameter; diff: the .param file")
    p.add_argument("value", nargs="?", metavar="VALUE", help="set: the new value")
    p.add_argument("--wait", type=float, default=10.0, metavar="S", help="seconds to wait for its heartbeat")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    add_link_argument(p)
    add_signing_argument(p)


def _number(text: str) -> float:
    from gcs.usage import UsageError

    try:
        value = float(text)
    except ValueError:
        raise UsageError(f"VALUE: not a number: {text!r}") from None
    if not math.isfinite(value):
        raise UsageError(f"VALUE: not a finite number: {text!r}")
    return value


def _shown(value: int | float) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def run(args: argparse.Namespace) -> int:
    from gcs.param_file import read_param_file
    from gcs.planning import load_file
    from gcs.signing import signing_key_from
    from gcs.usage import UsageError
    from vehicles.link.params import check_name

    need = {"get": 1, "set": 2, "diff": 1}[args.action]
    given = sum(x is not None for x in (args.name, args.value))
    if given != need:
        words = {"get": "NAME", "set": "NAME VALUE", "diff": "PARAMFILE"}[args.action]
        raise UsageError(f"param {args.action}: expected {words} after VEHICLE")
    saved = read_param_file(args.name) if args.action == "diff" else None
    if args.action != "diff":
        try:
            check_name(args.name)
        except ValueError as e:
            raise UsageError(f"NAME: {e}") from None
    value = _number(args.value) if args.action == "set" else None
    mission = load_file(args)
    if args.vehicle not in mission.vehicles:
        raise UsageError(f"VEHICLE: no vehicle {args.vehicle!r} in {args.file}; it has {', '.join(mission.vehicles)}")
    v = mission.vehicles[args.vehicle]
    return asyncio.run(_run(args, v.link, v.sysid, saved, value, signing_key_from(args)))


async def _run(args, url: str, sysid: int, saved: dict[str, float] | None, value: float | None, key) -> int:
    from vehicles.link import open_link

    async with open_link(url, signing_key=key, connect_wait=args.wait) as link:
        await link.vehicles.wait(sysid, timeout=args.wait)
        if args.action == "get":
            p = await link.params.get(sysid, args.name)
            print(json.dumps({"name": p.name, "value": p.value}) if args.json else f"{p.name} {_shown(p.value)}")
            return 0
        if args.action == "set":
            assert value is not None
            before = await link.params.get(sysid, args.name)
            p = await link.params.set(sysid, args.name, value)
            if args.json:
                print(json.dumps({"name": p.name, "value": p.value, "was": before.value}))
            else:
                print(f"{p.name} {_shown(before.value)} → {_shown(p.value)}")
            return 0
        assert saved is not None
        onboard = await link.params.list(sysid)
    return _diff(args, saved, {n: p.value for n, p in onboard.items()})


def _diff(args, saved: dict[str, float], onboard: dict[str, int | float]) -> int:
    """Print each parameter whose value differs (and those only one side has); exit 1 when any does, as diff."""
    rows: list[tuple[str, float, int | float | None]] = []  # name, the file's value, the vehicle's (None: lacks it)
    for name, want in saved.items():
        have = onboard.get(name)
        if have is None or not math.isclose(float(have), want, rel_tol=1e-6, abs_tol=1e-6):
            rows.append((name, want, have))
    only_vehicle = sorted(set(onboard) - set(saved))
    if args.json:
        differ = [{"name": n, "file": f, "vehicle": v} for n, f, v in rows]
        print(json.dumps({"differ": differ, "only_on_vehicle": only_vehicle}, indent=2))
    else:
        for name, want, have in rows:
            shown = "(not on the vehicle)" if have is None else _shown(have)
            print(f"{name:<16} vehicle {shown:<12} file {_shown(want)}")
        same = len(saved) - len(rows)
        print(
            f"{len(rows)} of {len(saved)} parameters in {args.name} differ ({same} the same); "
            f"{len(only_vehicle)} on the vehicle are not in the file"
        )
    return 1 if rows else 0
