"""The main job with nothing to set up: stub vehicles for the bundled paper mission, and the console on them."""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import logging
import socket
import sys
import tempfile
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import missions
from gcs.execution.monitor import MonitorConfig
from gcs.planning import plan_for
from gcs.signing import add_signing_argument, signing_key_from
from missions.loader import load_mission
from missions.model import Mission
from missions.net import ids
from missions.planner import PlannerConfig
from sitl_stub import faults as F
from sitl_stub.fleet import StubFleet
from vehicles.geo import to_local
from vehicles.link import SigningKey

if TYPE_CHECKING:  # the console package is imported only when the demo runs
    from gcs.console.live import LiveBackend

DEMO_MISSION = Path(missions.__file__).parent / "examples" / "paper-faults.yaml"
BUNDLED_LINK = "127.0.0.1:14550"  # every vehicle's link in the bundled file; the demo moves it to a free port
DEMO_SPEED = 2.5  # mission seconds per wall second: the 273 s plan plays in about two minutes
LATE_AFTER = 12.0  # mission seconds behind the initial plan before a vehicle is late (the slow rover)
WAYPOINT = 16  # MAV_CMD_NAV_WAYPOINT
ROAD = ("ford", "ridge")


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
        choices=[f.key for f in FAULTS],
        metavar="NAME",
        help="with --headless: inject this fault at its moment in the paper "
        f"({', '.join(f.key for f in FAULTS)}); may be repeated",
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


# -- the paper's faults, on the stub ------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class DemoFault:
    key: str  # for --fault
    label: str  # what the console's fault screen shows
    when: Callable[[dict[str, Any]], bool]  # headless: the record after which it is injected


def _firing_starts(task: str) -> Callable[[dict[str, Any]], bool]:
    return lambda r: r.get("type") == "firing" and task in r.get("started", ())


def _first_start(r: dict[str, Any]) -> bool:
    return r.get("type") == "started"


FAULTS: tuple[DemoFault, ...] = (
    DemoFault(key="ir-camera", label="IR camera fails on the stereo copter", when=_firing_starts("stereo")),
    DemoFault(key="slow-rover", label="rover slows to a quarter speed (late at the ford)", when=_first_start),
    DemoFault(key="lost-link", label="copter loses its radio link", when=_firing_starts("align")),
    DemoFault(key="blocked-road", label="road ford–ridge blocked in front of a rover", when=_first_start),
)


class DemoFaults:
    """The paper's faults injected into the stub fleet (a console FaultSource); `scheduled` are injected
    by themselves at their moment (headless). A slowdown or a blocked way lasts until the GCS notices."""

    who = "the stub"

    def __init__(self, stub: StubFleet | None, mission: Mission, *, scheduled: Sequence[str] = ()) -> None:
        self.stub, self.mission = stub, mission
        self.scheduled = [f for f in FAULTS if f.key in scheduled]
        self.lift: dict[tuple[str, str], Callable[[], None]] = {}  # (event kind, vehicle) -> undo, once noticed
        self.done: list[str] = []  # the keys of the faults injected, each once

    def names(self) -> tuple[str, ...]:
        return tuple(f.label for f in FAULTS)

    def injected(self) -> tuple[str, ...]:
        """The faults injected already (the console's menu marks them and offers them no more)."""
        return tuple(f.label for f in FAULTS if f.key in self.done)

    def inject(self, name: str, state) -> str:
        fault = next((f for f in FAULTS if name in (f.key, f.label)), None)
        if fault is None:
            raise F.StubConfigError(f"no demo fault {name!r}")
        if fault.key in self.done:
            raise F.StubConfigError(f"{fault.label}: injected already")
        text = self._inject(fault.key, state)
        self.done.append(fault.key)
        return text

    def _inject(self, key: str, state) -> str:
        schedule = state.schedule
        if key == "ir-camera":
            v = self._stereo_copter(schedule)
            self.stub.inject(v, F.PayloadFailure(service="cam_ir"))
            return f"{v}: IR camera fails (its payload heartbeat goes CRITICAL)"
        if key == "slow-rover":
            v = self._aligning_rover(schedule)
            self.stub.inject(v, F.Slow(factor=0.25))
            self.lift[("late", v)] = lambda: self.stub.inject(v, F.Slow(factor=1.0))
            return f"{v}: drives at a quarter of its speed"
        if key == "lost-link":
            v = self._busiest_copter(schedule, state)
            self.stub.inject(v, F.LinkLoss(duration=10_000))
            return f"{v}: radio link lost (it flies on, silent)"
        v, seq = self._rover_on_road(state)
        self.stub.inject(v, F.BlockedWay(seq=seq, short_m=15))  # lifted by the rover's next mission
        return f"{v}: the road {ROAD[0]}–{ROAD[1]} is blocked before item {seq}"

    def on_record(self, record: dict[str, Any], state) -> str | None:
        notes = []
        if record.get("type") == "event":
            undo = self.lift.pop((str(record.get("kind")), str(record.get("vehicle"))), None)
            if undo is not None:
                undo()
                notes.append(f"{record['vehicle']}: {self.who} lifts its {record['kind']} fault (the GCS has noticed)")
        for f in list(self.scheduled):
            if f.when(record):
                self.scheduled.remove(f)
                try:
                    notes.append("injected: " + self.inject(f.key, state))
                except F.StubConfigError as e:
                    notes.append(f"{f.key} not injected: {e}")
        return "; ".join(notes) or None

    # -- who suffers it, from the current plan -------------------------------------------------------

    def _kind(self, v: str) -> str:
        return self.mission.vehicles[v].kind

    def _stereo_copter(self, schedule) -> str:
        if schedule is not None:
            for t in schedule.tasks:
                if t.task == "stereo":
                    ir = sorted(
                        (v for v, u in t.agents.items() if u.get("cam_ir") and self._kind(v) == "copter"), reverse=True
                    )
                    if ir:
                        return ir[0]
        raise F.StubConfigError("no copter takes the stereo picture with its IR camera in the current plan")

    def _aligning_rover(self, schedule) -> str:
        if schedule is not None:
            for t in schedule.tasks:
                if t.task == "align":
                    rovers = sorted(v for v in t.agents if self._kind(v) == "rover")
                    if rovers:
                        return rovers[0]
        return min(v for v in self.mission.vehicles if self._kind(v) == "rover")

    def _busiest_copter(self, schedule, state) -> str:
        copters = sorted(v for v in self.mission.vehicles if self._kind(v) == "copter")
        if schedule is None:
            return copters[-1]
        count = {v: sum(v in t.agents for t in schedule.tasks if t.task not in state.done_tasks) for v in copters}
        return max(reversed(copters), key=lambda v: count[v])

    def _rover_on_road(self, state) -> tuple[str, int]:
        """A rover still to drive the blocked road, and the seq of its way point at the road's far end."""
        schedule, now = state.schedule, state.now or 0.0
        if schedule is None:
            raise F.StubConfigError("plan first: the blocked road needs a rover's route")
        points = self.mission.map.points
        for leg in sorted(schedule.travel, key=lambda lg: lg.start):
            if self._kind(leg.agent) != "rover" or leg.end < now:
                continue
            for a, b in zip(leg.path, leg.path[1:], strict=False):
                if {a, b} != set(ROAD):
                    continue
                current = state.current_item.get(leg.agent, 0)
                for it in state.items.get(leg.agent, ()):
                    if it.command != WAYPOINT or it.seq <= current or not ids.is_transit(it.ref or ""):
                        continue
                    east, north = to_local(self.mission.origin.lat, self.mission.origin.lon, it.x, it.y)
                    if abs(east - points[b][0]) < 2 and abs(north - points[b][1]) < 2:
                        return leg.agent, it.seq
        raise F.StubConfigError(f"no rover is still to drive the road {ROAD[0]}–{ROAD[1]}")


# -- the command ---------------------------------------------------------------------------------------


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that nothing uses now (the kernel's pick)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def demo_mission(folder: Path) -> Path:
    """A copy of the bundled paper-faults mission whose vehicles talk to the GCS on a free local port."""
    text = DEMO_MISSION.read_text(encoding="utf-8").replace(BUNDLED_LINK, f"127.0.0.1:{free_udp_port()}")
    path = folder / DEMO_MISSION.name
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
) -> Iterator[LiveBackend]:
    """A stub fleet in a thread for the demo mission (on a free port) and a LiveBackend on it; both are
    stopped on exit. The backend's `fault_source` is the DemoFaults (its `stub` the fleet). With
    `signing_key` both sides sign with it."""
    from gcs.console.live import LiveBackend

    with tempfile.TemporaryDirectory(prefix="elaia-demo-") as tmp:
        path = demo_mission(Path(tmp))
        mission = load_mission(path)
        stub = StubFleet.from_mission_file(
            path, speedup=speed, signing_key=signing_key.secret if signing_key else None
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
            )
            yield backend
        finally:
            if backend is not None:
                backend.shutdown()
            stub.close()


def run(args: argparse.Namespace) -> int:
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
    from gcs import sitl

    if not sitl.enter_reexec_namespace():
        why = sitl.sitl_unavailable()
        if why:
            print(f"gcs demo --ardupilot: {why}", file=sys.stderr)
            return 1
        return sitl.reexec_in_private_netns(sys.argv[1:])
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
    from gcs import px4_sitl, sitl

    if not sitl.enter_reexec_namespace():
        why = px4_sitl.px4_unavailable() or sitl.sitl_unavailable()
        if why:
            print(f"gcs demo --px4: {why}", file=sys.stderr)
            return 1
        return sitl.reexec_in_private_netns(sys.argv[1:])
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
