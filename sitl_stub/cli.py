"""`sitl-stub`: start stub vehicles for a mission file, or from --vehicle flags.

sitl-stub missions/examples/paper.yaml --speedup 10
sitl-stub --vehicle copter:11 --vehicle rover:12 --link udpout://127.0.0.1:14550
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import logging
import signal
import sys
from collections.abc import Sequence

from sitl_stub import faults as F
from sitl_stub.firmware import FIRMWARES
from sitl_stub.fleet import StubFleet, load_signing_key
from sitl_stub.gcs_filter import GCS_SYSID
from sitl_stub.kinematics import offset
from sitl_stub.vehicle import BOOT_TIME_S, KINDS, VehicleSpec

DEFAULT_ORIGIN = (-35.363261, 149.165230, 584.0)  # ArduPilot SITL's default home (CMAC)


def build_parser() -> argparse.ArgumentParser:
    """The command-line parser."""
    p = argparse.ArgumentParser(
        prog="sitl-stub",
        description="Pure-Python MAVLink stub vehicles (copters and rovers speaking ArduPilot or PX4).",
        epilog="A link URL is the GCS's side: udpin://H:P (GCS listens; the stub sends there), "
        "udpout://H:P (GCS sends there; the stub binds it), tcp://H:P (the stub serves TCP).",
    )
    p.add_argument("file", nargs="?", help="mission YAML file: its vehicles start on their links")
    p.add_argument(
        "--vehicle",
        action="append",
        default=[],
        metavar="KIND:SYSID[:FIRMWARE][:SERVICES]",
        help="add a vehicle, e.g. copter:11, copter:11:px4 or rover:12:cam_eo,marker (repeatable); "
        "FIRMWARE is ardupilot (the default) or px4",
    )
    p.add_argument("--link", help="link URL for --vehicle vehicles; with FILE, overrides every link")
    p.add_argument(
        "--origin",
        default=None,
        metavar="LAT,LON[,ALT]",
        help="home of --vehicle vehicles (default ArduPilot SITL's CMAC)",
    )
    p.add_argument("--speed", type=float, default=None, help="speed of --vehicle vehicles, m/s")
    p.add_argument(
        "--speedup",
        type=float,
        default=1.0,
        metavar="K",
        help="simulated time runs K times faster (protocol timers stay wall-clock)",
    )
    p.add_argument("--faults", metavar="SCENARIO.yaml", help="fault scenario file")
    p.add_argument(
        "--signing-key",
        metavar="FILE",
        help="MAVLink 2 signing key file: 64 hex digits, a passphrase (SHA-256, as MAVProxy and the "
        "GCS take it) or 32 bytes; else $ELAIA_SIGNING_KEY. Never the key itself: it would show "
        "in ps",
    )
    p.add_argument(
        "--ardupilot-legacy",
        action="store_true",
        help="request upload items with legacy MISSION_REQUEST, as ArduPilot 4.x does",
    )
    p.add_argument(
        "--ready-after",
        type=float,
        default=3.0,
        metavar="S",
        help="no position estimate (arming and position modes refused) until S simulated "
        "seconds after boot (default 3)",
    )
    p.add_argument(
        "--boot-time",
        type=float,
        default=BOOT_TIME_S,
        metavar="S",
        help="heartbeat says MAV_STATE_BOOT and MISSION_COUNT gets NO_SPACE for S simulated "
        f"seconds after boot, as on ArduPilot (default {BOOT_TIME_S:g})",
    )
    p.add_argument(
        "--duration",
        type=float,
        default=None,
        metavar="S",
        help="stop after S wall-clock seconds (default: run until Ctrl-C)",
    )
    p.add_argument(
        "--gcs-sysid",
        action="append",
        metavar="N",
        help="a ground station sysid the vehicles obey (repeatable; default 255, as MAV_GCS_SYSID); "
        "frames from any other sysid are ignored, as ArduPilot does with MAV_OPTIONS bit 0. "
        "'any' obeys every sysid (ArduPilot's default)",
    )
    p.add_argument("-v", "--verbose", action="store_true", help="log faults and link errors")
    return p


def _vehicle_specs(args: argparse.Namespace) -> list[VehicleSpec]:
    lat, lon, alt = DEFAULT_ORIGIN
    if args.origin:
        try:
            parts = [float(x) for x in args.origin.split(",")]
        except ValueError:
            raise F.StubConfigError(f"--origin {args.origin!r}: expected LAT,LON[,ALT]") from None
        if len(parts) not in (2, 3):
            raise F.StubConfigError(f"--origin {args.origin!r}: expected LAT,LON[,ALT]")
        lat, lon = parts[0], parts[1]
        alt = parts[2] if len(parts) == 3 else 0.0
    specs = []
    for i, text in enumerate(args.vehicle):
        kind, _, rest = text.partition(":")
        sysid_s, _, services = rest.partition(":")
        firmware, _, more = services.partition(":")
        if firmware in FIRMWARES:
            services = more
        else:
            firmware = "ardupilot"
        if kind not in KINDS or not sysid_s.isdigit():
            raise F.StubConfigError(
                f"--vehicle {text!r}: expected KIND:SYSID[:FIRMWARE][:SERVICES], KIND copter or rover, "
                f"FIRMWARE {' or '.join(FIRMWARES)}"
            )
        # Side by side, 5 m apart, so that their positions differ.
        vlat, vlon = offset(lat, lon, 5.0 * i, 0.0)
        specs.append(
            VehicleSpec(
                kind=kind,
                sysid=int(sysid_s),
                lat=vlat,
                lon=vlon,
                alt=alt,
                speed=args.speed,
                name=f"{kind}{sysid_s}",
                services=tuple(s for s in services.split(",") if s),
                firmware=firmware,
            )
        )
    return specs


def _gcs_sysids(given: list[str] | None) -> tuple[int, ...] | None:
    if not given:
        return (GCS_SYSID,)
    if given == ["any"]:
        return None
    try:
        return tuple(int(g) for g in given)
    except ValueError:
        raise F.StubConfigError(f"--gcs-sysid takes numbers 1..255 or 'any' alone, got {given!r}") from None


def make_fleet(args: argparse.Namespace) -> StubFleet:
    """The fleet the arguments describe."""
    scenario = F.load_scenario(args.faults) if args.faults else ()
    common = dict(
        speedup=args.speedup,
        faults=scenario,
        signing_key=load_signing_key(args.signing_key),
        ardupilot_legacy=args.ardupilot_legacy,
        ready_after=args.ready_after,
        boot_time=args.boot_time,
        gcs_sysids=_gcs_sysids(args.gcs_sysid),
    )
    if args.file:
        if args.vehicle:
            raise F.StubConfigError("give either a mission FILE or --vehicle flags, not both")
        return StubFleet.from_mission_file(args.file, link=args.link, **common)
    if not args.vehicle:
        raise F.StubConfigError("nothing to simulate: give a mission FILE or --vehicle KIND:SYSID")
    if not args.link:
        raise F.StubConfigError("--vehicle needs --link URL (e.g. udpout://127.0.0.1:14550)")
    return StubFleet(_vehicle_specs(args), link=args.link, **common)


async def _serve(fleet: StubFleet, duration: float | None) -> None:
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        with contextlib.suppress(NotImplementedError, RuntimeError):
            loop.add_signal_handler(sig, stop.set)
    async with fleet:
        for sysid, v in fleet.vehicles.items():
            url = fleet.link_of(sysid)
            host, port = fleet.address(url)
            payloads = ", ".join(f"{p.service}={p.compid}" for p in v.payloads)
            print(
                f"sitl-stub: {v.kind} sysid {sysid}"
                f"{' (' + v.spec.name + ')' if v.spec.name else ''} on {url}"
                f" [stub socket {host}:{port}]; {v.firmware.name}{'; payloads ' + payloads if payloads else ''}",
                flush=True,
            )
        print(f"sitl-stub: running at speedup {fleet.speedup:g}; Ctrl-C to stop", flush=True)
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(stop.wait(), duration)
    print("sitl-stub: stopped", flush=True)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the `sitl-stub` console script."""
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING, format="sitl-stub: %(message)s")
    try:
        fleet = make_fleet(args)
        asyncio.run(_serve(fleet, args.duration))
    except F.StubConfigError as exc:
        print(f"sitl-stub: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("sitl-stub: stopped", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
