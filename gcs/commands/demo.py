"""The main job with nothing to set up: stub vehicles for the bundled paper mission, and the console on them."""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import importlib.util
import json
import logging
import socket
import sys
import tempfile
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from gcs.arguments import add_out_argument, add_signing_argument, out_urls
from gcs.demo_fault_list import ALL_FAULTS, FAULTS, SURVEY_FAULTS

if TYPE_CHECKING:  # the console, the stub and the solver are imported only when the demo runs
    from gcs.console.live import LiveBackend
    from missions.planner import PlannerConfig
    from vehicles.link import SigningKey


def _examples() -> Path:
    """missions/examples, found without importing `missions` (which loads the solver)."""
    spec = importlib.util.find_spec("missions")
    assert spec is not None and spec.submodule_search_locations
    return Path(next(iter(spec.submodule_search_locations))) / "examples"


DEMO_MISSION = _examples() / "paper-faults.yaml"
SURVEY_MISSION = _examples() / "survey.yaml"  # --survey: two copters map a field with a pond, a rover its road
SURVEY_FAULT_MISSION = _examples() / "survey-faults.yaml"  # the same, the others able to meet without a copter
SURVEY_SPEED = 10.0  # the 405 s survey plan in about 40 s
BUNDLED_LINK = "127.0.0.1:14550"  # every vehicle's link in the bundled file; the demo moves it to a free port
DEMO_SPEED = 2.5  # mission seconds per wall second: the 273 s plan plays in about two minutes
LATE_AFTER = 12.0  # mission seconds behind the initial plan before a vehicle is late (the slow rover)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--headless",
        action="store_true",
        help="no console: plan, upload, start and run to the end, repairs adopted at once; "
        "the runner's records as JSON lines on stdout, the log on stderr (for CI)",
    )
    p.add_argument(
        "--speed",
        type=float,
        default=DEMO_SPEED,
        metavar="K",
        help=f"mission seconds per wall second (default {DEMO_SPEED:g}: about two minutes)",
    )
    p.add_argument(
        "--fault",
        action="append",
        default=[],
        choices=[f.key for f in ALL_FAULTS],
        metavar="NAME",
        help="with --headless: inject this fault at its moment in the paper "
        f"({', '.join(f.key for f in FAULTS)}) or, with --survey, in the survey "
        f"({', '.join(f.key for f in SURVEY_FAULTS)}); may be repeated",
    )
    p.add_argument(
        "--survey",
        action="store_true",
        help="the survey instead of the paper: two copters map a field round a pond, the rover sweeps the "
        f"road, all meet (missions/examples/survey.yaml; default speed {SURVEY_SPEED:g}); the photos are "
        "counted from the vehicles' CAMERA_FEEDBACK and the coverage said at the end; --fault copter-lost "
        "cuts a copter's link after its first lane and the other re-flies its piece",
    )
    p.add_argument(
        "--ask",
        action="store_true",
        help="the console asks before adopting each repair (default: adopted at once; m toggles). "
        "The fleet does not wait: a slow answer can let a window close",
    )
    p.add_argument(
        "--max-seconds",
        type=float,
        default=600.0,
        metavar="S",
        help="wall seconds after which every vehicle is aborted (default 600)",
    )
    p.add_argument("--tlog", metavar="DIR", help="record a .tlog per link in DIR (made if missing)")
    p.add_argument(
        "--plan",
        metavar="PLAN.json",
        help="fly this saved plan of the bundled paper-faults mission (gcs plan "
        "missions/examples/paper-faults.yaml --out PLAN.json) instead of solving; refused, with the "
        "reasons, if it does not fit the mission",
    )
    p.add_argument(
        "--px4",
        action="store_true",
        help="fly a mixed fleet on real firmware: a PX4 SITL quad (../shared/px4-sitl) and an ArduRover "
        "SITL meeting at a point (missions/examples/mixed-px4.yaml), in real time, in a private "
        "network namespace; no faults",
    )
    p.add_argument(
        "--ardupilot",
        action="store_true",
        help="fly real ArduPilot SITL (two ArduCopter, two ArduRover from ../shared/ardupilot-sitl or "
        "$ELAIA_ARDUPILOT_SITL) instead of the stub, in a private network namespace",
    )
    add_signing_argument(p)  # the stub fleet is given the same key: both sides sign
    add_out_argument(p)


# -- the command ---------------------------------------------------------------------------------------


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that nothing uses now (the kernel's pick)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def demo_mission(folder: Path, source: Path = DEMO_MISSION) -> Path:
    """A copy of a bundled mission (the paper-faults one) whose vehicles talk to the GCS on a free local port."""
    text = source.read_text(encoding="utf-8").replace(BUNDLED_LINK, f"127.0.0.1:{free_udp_port()}")
    path = folder / source.name
    path.write_text(text, encoding="utf-8")
    return path


@contextlib.contextmanager
def demo_backend(
    speed: float = DEMO_SPEED,
    *,
    scheduled: Sequence[str] = (),
    max_seconds: float | None = 600.0,
    on_record: Callable[[dict[str, Any]], None] | None = None,
    planner: PlannerConfig | None = None,
    auto_repair: bool = True,
    tlog_dir: str | None = None,
    signing_key: SigningKey | None = None,
    outs: tuple[str, ...] = (),
    source: Path = DEMO_MISSION,
) -> Iterator[LiveBackend]:
    """A stub fleet in a thread for the demo mission (on a free port) and a LiveBackend on it; both are
    stopped on exit. The backend's `fault_source` is the DemoFaults (its `stub` the fleet). With
    `signing_key` both sides sign with it."""
    from gcs.console.live import LiveBackend
    from gcs.demo_faults import DemoFaults
    from gcs.execution.monitor import MonitorConfig
    from missions.loader import load_mission
    from missions.planner import PlannerConfig
    from sitl_stub.fleet import StubFleet

    with tempfile.TemporaryDirectory(prefix="elaia-demo-") as tmp:
        path = demo_mission(Path(tmp), source)
        mission = load_mission(path)
        stub = StubFleet.from_mission_file(
            path,
            speedup=speed,
            signing_key=signing_key.secret if signing_key else None,
            # with --out another GCS of any sysid commands the vehicles too, as ArduPilot lets it by default
            # (MAV_OPTIONS 0); without, they obey this GCS only
            **({"gcs_sysids": None} if outs else {}),
        ).run_in_thread()
        backend = None
        try:
            backend = LiveBackend(
                path,
                mission,
                time_scale=speed,
                faults=DemoFaults(stub, mission, scheduled=scheduled),
                max_seconds=max_seconds,
                planner_config=planner or PlannerConfig(workers=2, seed=0, time_limit=10),
                monitor=MonitorConfig(late_after=LATE_AFTER),
                on_record=on_record,
                auto_repair=auto_repair,
                tlog_dir=tlog_dir,
                signing_key=signing_key,
                outs=outs,
            )
            yield backend
        finally:
            if backend is not None:
                backend.shutdown()
            stub.close()


def run(args: argparse.Namespace) -> int:
    from gcs.planning import plan_for
    from gcs.signing import signing_key_from
    from missions.loader import load_mission

    survey_keys = {f.key for f in SURVEY_FAULTS}
    if args.survey:
        if set(args.fault) - survey_keys or args.plan or args.px4 or args.ardupilot:
            print(
                "gcs demo --survey: --plan, --px4, --ardupilot and the paper's faults are for the paper mission",
                file=sys.stderr,
            )
            return 2
        if args.speed == DEMO_SPEED:
            args.speed = SURVEY_SPEED
    elif set(args.fault) & survey_keys:
        print("gcs demo: --fault copter-lost is for --survey", file=sys.stderr)
        return 2
    if not args.speed > 0:
        print("gcs demo: --speed must be > 0", file=sys.stderr)
        return 2
    if args.fault and not args.headless:
        print("gcs demo: --fault is for --headless; in the console press f", file=sys.stderr)
        return 2
    if not args.headless and not sys.stdout.isatty():
        print("gcs demo: the console needs a terminal; use --headless for JSON lines", file=sys.stderr)
        return 2
    if args.tlog:
        try:
            Path(args.tlog).mkdir(parents=True, exist_ok=True)
        except OSError as e:
            print(f"gcs demo: cannot make --tlog {args.tlog}: {e.strerror}", file=sys.stderr)
            return 2
    saved = plan_for(load_mission(DEMO_MISSION), args.plan) if args.plan else None  # before any vehicle starts
    outs = out_urls(args)
    if outs and (args.px4 or args.ardupilot):
        print("gcs demo: --out is for the stub fleet (SITL runs in a private network namespace)", file=sys.stderr)
        return 2
    if args.px4:
        if args.fault or args.plan or args.signing_key or args.ardupilot:
            print(
                "gcs demo --px4: --fault, --plan, --signing-key and --ardupilot are for the paper mission",
                file=sys.stderr,
            )
            return 2
        return _on_px4(args)
    if args.ardupilot:
        if args.signing_key:
            print("gcs demo: --signing-key is for the stub fleet; ArduPilot SITL is given no key here", file=sys.stderr)
            return 2
        return _on_ardupilot(args, saved)
    signing_key = signing_key_from(args)
    # the stub's warnings would scribble over the console; its faults are the demo's own
    logging.getLogger("sitl_stub").addHandler(logging.NullHandler())
    logging.getLogger("sitl_stub").propagate = False
    with demo_backend(
        args.speed,
        scheduled=args.fault,
        max_seconds=args.max_seconds,
        on_record=_print_record if args.headless else None,
        auto_repair=args.headless or not args.ask,
        tlog_dir=args.tlog,
        signing_key=signing_key,
        outs=outs,
        source=(SURVEY_FAULT_MISSION if args.fault else SURVEY_MISSION) if args.survey else DEMO_MISSION,
    ) as backend:
        return _play(backend, args, saved)


def _play(backend, args: argparse.Namespace, saved=None) -> int:
    if saved is not None:
        backend.use_plan(saved, args.plan)  # checked again against the fleet's copy of the mission
    if args.headless:
        return asyncio.run(_headless(backend))
    from gcs.console.app import ConsoleApp

    app = ConsoleApp(backend, plan_on_start=True)
    app.run()
    return app.return_code or 0


def _on_ardupilot(args: argparse.Namespace, saved=None) -> int:
    """The demo on SITL vehicles: re-run in a private network namespace (SITL listens on every interface)."""
    from gcs import netns, sitl

    if not netns.enter_reexec_namespace():
        why = sitl.sitl_unavailable()
        if why:
            print(f"gcs demo --ardupilot: {why}", file=sys.stderr)
            return 1
        return netns.reexec_in_private_netns(sys.argv[1:])
    from gcs.demo_ardupilot import ardupilot_backend

    def ready(text: str) -> None:
        print(f"gcs demo: ArduPilot SITL at speedup {args.speed:g}: {text}", file=sys.stderr, flush=True)

    with ardupilot_backend(
        args.speed,
        scheduled=args.fault,
        max_seconds=args.max_seconds,
        on_record=_print_record if args.headless else None,
        auto_repair=args.headless or not args.ask,
        on_ready=ready,
        tlog_dir=args.tlog,
    ) as backend:
        return _play(backend, args, saved)


def _on_px4(args: argparse.Namespace) -> int:
    """The mixed PX4 + ArduPilot demo: re-run in a private network namespace, then fly it."""
    from gcs import netns, px4_sitl, sitl

    if not netns.enter_reexec_namespace():
        why = px4_sitl.px4_unavailable() or sitl.sitl_unavailable()
        if why:
            print(f"gcs demo --px4: {why}", file=sys.stderr)
            return 1
        return netns.reexec_in_private_netns(sys.argv[1:])
    from gcs.demo_px4 import px4_backend

    def ready(text: str) -> None:
        print(f"gcs demo: PX4 and ArduPilot SITL in real time: {text}", file=sys.stderr, flush=True)

    with px4_backend(
        max_seconds=args.max_seconds,
        on_record=_print_record if args.headless else None,
        auto_repair=args.headless or not args.ask,
        on_ready=ready,
        tlog_dir=args.tlog,
    ) as backend:
        return _play(backend, args)


def _print_record(record: dict[str, Any]) -> None:
    print(json.dumps(record, separators=(",", ":")), flush=True)


async def _headless(backend) -> int:
    from gcs.console.model import ConsoleActionError

    shown = 0

    def show(state) -> None:  # the console's event log, on stderr
        nonlocal shown
        for e in state.events[shown:]:
            t = "" if e.time is None else f"{e.time:6.1f}"
            print(f"{t:>6} {e.kind:<9} {e.text}", file=sys.stderr, flush=True)
        shown = len(state.events)

    backend.connect(show)
    try:
        await backend.plan()
        if backend.state.schedule is None:
            return 1
        await backend.start()
        status = await backend.wait_finished()
    except ConsoleActionError as e:
        print(f"gcs demo: {e}", file=sys.stderr)
        return 1
    finally:
        await backend.close()
    print(f"gcs demo: mission {status}", file=sys.stderr)
    return 0 if status == "complete" else 1
