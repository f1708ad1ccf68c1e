"""Shared by the console tests: a fixed fleet state, a recording backend, screen text and snapshots."""

from __future__ import annotations

import asyncio
import io
import json
import os
from dataclasses import replace
from pathlib import Path

import pytest
from rich.console import Console

from gcs.console.model import (
    ActionUnavailable,
    ConsoleState,
    EventRow,
    Publish,
    RepairProposal,
    UploadCallback,
    VehicleMessage,
    VehicleRow,
    initial_state,
)
from gcs.fleetplan import prepare
from missions import Mission, Schedule, load_mission
from missions.net.hierarchy import team_plan
from tests.conftest import until
from vehicles.geo import to_latlon
from vehicles.link.registry import Battery, Gps, Home, Position, VehicleState

HERE = Path(__file__).resolve().parent
SNAPSHOTS = HERE / "snapshots"
PAPER = HERE.parent.parent / "missions" / "examples" / "paper.yaml"


def paper() -> Mission:
    return load_mission(PAPER)


def fixed_schedule() -> Schedule:
    """The paper plan as saved once, so that snapshots do not follow the solver's every change."""
    return Schedule.from_dict(json.loads(SNAPSHOTS.joinpath("paper_schedule.json").read_text()))


def _registry_state(
    mission: Mission,
    name: str,
    *,
    east: float,
    north: float,
    mode: str,
    armed: bool,
    battery: int | None,
    heard: float,
    seq: int | None,
    total: int | None,
    alt: float = 30.0,
    speed: float = 0.0,
    gps: tuple[int, int | None] | None = (3, 10),
    home: tuple[float, float] | None = (0.0, 0.0),
) -> VehicleState:
    v = mission.vehicles[name]
    o = mission.origin
    lat, lon = to_latlon(o.lat, o.lon, east, north)
    at_home = (
        None
        if home is None
        else Home(lat=to_latlon(o.lat, o.lon, *home)[0], lon=to_latlon(o.lat, o.lon, *home)[1], alt=150.0, time=0.0)
    )
    start = to_latlon(o.lat, o.lon, *mission.map.points[v.start])
    return VehicleState(
        sysid=v.sysid,
        compid=1,
        kind=v.kind,
        mav_type=2 if v.kind == "copter" else 10,
        autopilot=3,
        custom_mode=3,
        mode=mode,
        armed=armed,
        system_status=4,
        last_heartbeat=heard,
        first_seen=0.0,
        position=Position(
            lat=lat, lon=lon, alt=150.0 + alt, relative_alt=alt, heading=None, time=heard, ground_speed=speed
        ),
        battery=None if battery is None else Battery(voltage=12.0, current=1.0, remaining=battery, time=heard),
        current_seq=seq,
        mission_total=total,
        gps=None if gps is None else Gps(fix_type=gps[0], satellites=gps[1], hdop=0.8, time=heard),
        home=at_home,
        first_fix=Position(lat=start[0], lon=start[1], alt=150.0, relative_alt=0.0, heading=None, time=0.0),
    )


def fixed_state() -> ConsoleState:
    """Mid-mission at t=120 s: a and b flying, c healthy, d's link late and its GPS poor; one repair proposed."""
    mission = paper()
    schedule = fixed_schedule()
    fleet = prepare(mission, schedule)
    link_now = 1000.0
    rows = (
        VehicleRow.from_state(
            mission,
            "a",
            _registry_state(
                mission,
                "a",
                east=380,
                north=300,
                mode="AUTO",
                armed=True,
                battery=81,
                heard=link_now - 0.4,
                seq=8,
                total=17,
                speed=9.8,
                gps=(3, 14),
            ),
            link_now=link_now,
        ),
        VehicleRow.from_state(
            mission,
            "b",
            _registry_state(
                mission,
                "b",
                east=420,
                north=260,
                mode="AUTO",
                armed=True,
                battery=77,
                heard=link_now - 0.9,
                seq=3,
                total=12,
                alt=4.2,
                speed=0.3,
                gps=(6, 19),
            ),
            link_now=link_now,
        ),
        VehicleRow.from_state(
            mission,
            "c",
            _registry_state(
                mission,
                "c",
                east=205,
                north=240,
                mode="AUTO",
                armed=True,
                battery=None,
                heard=link_now - 1.2,
                seq=2,
                total=9,
                alt=0.1,
                speed=4.5,
                gps=(3, 11),
            ),
            link_now=link_now,
        ),
        VehicleRow.from_state(
            mission,
            "d",
            _registry_state(
                mission,
                "d",
                east=150,
                north=190,
                mode="HOLD",
                armed=True,
                battery=64,
                heard=link_now - 3.5,
                seq=2,
                total=9,
                alt=-0.2,
                gps=(1, 4),
                home=None,
            ),
            link_now=link_now,
        ),
    )
    messages = (
        VehicleMessage(vehicle="a", severity="CRITICAL", text="PreArm: Need Position Estimate", clock="10:00:02"),
        VehicleMessage(vehicle="a", severity="INFO", text="Arming motors", time=0.0, clock="10:00:09"),
        VehicleMessage(vehicle="c", severity="INFO", text="Throttle armed", time=0.0, clock="10:00:09"),
        VehicleMessage(vehicle="a", severity="INFO", text="Reached command #3", time=48.0, clock="10:00:28"),
        VehicleMessage(vehicle="d", severity="WARNING", text="GPS 1: not healthy", time=97.0, clock="10:00:48"),
        VehicleMessage(vehicle="b", severity="NOTICE", text="Mission: 4 Loiter", time=110.0, clock="10:00:53"),
    )
    events = (
        EventRow(time=None, kind="plan", text="optimal, objective -19.45, makespan 210 s, 5 tasks, dropped align"),
        EventRow(time=0.0, kind="start", text="4 vehicles armed, AUTO"),
        EventRow(time=97.0, kind="vehicle", text="d WARNING: GPS 1: not healthy", severity="warning"),
        EventRow(time=98.0, kind="event", text="d: heartbeat late (3.5 s)", severity="warning"),
        EventRow(
            time=101.0, kind="diagnosis", text="d late for reach_ridge; impacts stereo, rendezvous", severity="error"
        ),
        EventRow(time=102.0, kind="repair", text="proposal r1: reach_ridge by c alone (level AB)"),
    )
    tracks = {
        "a": ((0.0, 0.0), (60.0, 100.0), (120.0, 200.0), (250.0, 420.0), (320.0, 360.0), (380.0, 300.0)),
        "b": ((0.0, 0.0), (210.0, 130.0), (420.0, 260.0)),
        "c": ((0.0, 0.0), (100.0, 100.0), (160.0, 200.0), (205.0, 240.0)),
    }
    proposal = RepairProposal(
        id="r1",
        summary="reach_ridge done by c alone",
        tasks_changed=("reach_ridge",),
        vehicles_changed=("c", "d"),
        objective_before=-19.45,
        objective_after=-12.3,
    )
    return replace(
        initial_state(mission),
        schedule=schedule,
        net=fleet.net,
        hierarchy=team_plan(fleet.net),
        marking={
            "p:transit:a:2": frozenset("a"),
            "p:transit:b:1": frozenset("b"),
            "p:transit:c:1": frozenset("c"),
            "p:transit:d:1": frozenset("d"),
        },
        vehicles=rows,
        items=dict(fleet.items),
        current_item={"a": 8},
        events=events,
        proposals=(proposal,),
        now=120.0,
        late_tasks=frozenset({"reach_ridge"}),
        done_tasks=frozenset({"scout"}),
        messages=messages,
        tracks=tracks,
    )


class RecordingBackend:
    """A backend test double: serves a given state and records every call (the live one is not written yet)."""

    def __init__(self, state: ConsoleState, *, faults: tuple[str, ...] = (), fail: frozenset[str] = frozenset()):
        self.state = state
        self.calls: list[tuple] = []
        self._faults = faults
        self._fail = fail
        self.publish: Publish | None = None
        self.closed = False
        self.holding: tuple[str, ...] | None = None  # what reject() says is left holding
        self.claims: list[tuple[str, str, str]] = []  # what claimants() says: (vehicle, bound, claimant)

    def connect(self, publish: Publish, start=None) -> ConsoleState:
        self.publish = publish
        return self.state

    def faults(self) -> tuple[str, ...]:
        return self._faults

    async def _record(self, name: str, *args) -> None:
        self.calls.append((name, *args))
        if name in self._fail:
            raise ActionUnavailable(f"{name} refused by the test backend")

    async def plan(self) -> None:
        await self._record("plan")

    async def upload(self, progress: UploadCallback) -> None:
        await self._record("upload")
        progress("a", 3, 10)
        progress("b", 12, 12)

    async def start(self) -> None:
        await self._record("start")

    async def pause(self) -> None:
        await self._record("pause")

    async def resume(self) -> None:
        await self._record("resume")

    async def hold(self, vehicle: str | None) -> None:
        await self._record("hold", vehicle)

    async def rtl(self, vehicle: str | None) -> None:
        await self._record("rtl", vehicle)

    async def land(self, vehicle: str | None) -> None:
        await self._record("land", vehicle)

    async def disarm(self, vehicle: str | None, *, force: bool = False) -> None:
        await self._record("force-disarm" if force else "disarm", vehicle)

    async def leave(self) -> None:
        await self._record("leave")

    async def goto(self, vehicle: str, target) -> None:
        await self._record("goto", vehicle, target)

    def claimants(self) -> list[tuple[str, str, str]]:
        return list(self.claims)

    async def accept_peer(self, vehicle: str, address: str | None) -> None:
        await self._record("accept", vehicle, address)

    async def replan(self) -> None:
        await self._record("replan")

    async def approve(self, proposal: str) -> None:
        await self._record("approve", proposal)

    async def reject(self, proposal: str) -> tuple[str, ...] | None:
        await self._record("reject", proposal)
        return self.holding

    async def set_auto_repair(self, on: bool) -> None:
        await self._record("auto", on)

    async def inject_fault(self, name: str) -> None:
        await self._record("fault", name)

    async def close(self) -> None:
        self.closed = True


def screen_text(app) -> str:
    """The whole screen as plain text, as a terminal without colour would show it."""
    width, height = app.size
    console = Console(
        width=width,
        height=height,
        file=io.StringIO(),
        record=True,
        color_system=None,
        legacy_windows=False,
        force_terminal=False,
    )
    console.print(app.screen._compositor.render_update(full=True, screen_stack=app._background_screens))
    return "\n".join(line.rstrip() for line in console.export_text().splitlines()) + "\n"


def check_snapshot(name: str, text: str) -> None:
    """Compare with tests/console/snapshots/NAME.txt; UPDATE_SNAPSHOTS=1 rewrites it."""
    path = SNAPSHOTS / f"{name}.txt"
    if os.environ.get("UPDATE_SNAPSHOTS") == "1":
        path.write_text(text, encoding="utf-8")
    if not path.exists():
        path.write_text(text, encoding="utf-8")
        pytest.fail(f"snapshot {path.name} written: review it, then run again")
    expected = path.read_text(encoding="utf-8")
    assert text == expected, f"{name} differs from {path.name} (UPDATE_SNAPSHOTS=1 to accept):\n{text}"


def log_text(app) -> str:
    """The console's event log, one line per event, for a failure message."""
    return "\n".join(f"{e.kind}: {e.text}" for e in app.events())


def _context(app) -> str:
    """The end of the log and what the fleet table says of each vehicle, for a failure message."""
    rows = app.state.vehicles if app.state is not None else ()
    fleet = "; ".join(
        f"{r.name} {r.mode} {'armed' if r.armed else 'disarmed'} item {r.current_item} alt {r.altitude} "
        f"heard {r.heartbeat_age}"
        for r in rows
    )
    return f"fleet: {fleet}\nlog:\n" + log_text(app)[-3000:]


async def app_until(app, pilot, pred, what: str, timeout: float = 40.0) -> None:
    """`until` for a console test: the app runs meanwhile, and a failure shows the end of its log.

    It polls with plain sleeps, then lets the screen catch up once: a pilot pause walks every widget, and on
    the one loop the console shares with the run, pausing every 50 ms slowed the run itself (the mission
    clock of a live test read telemetry late)."""
    await until(pred, timeout, what, pause=asyncio.sleep, step=0.05, context=lambda: _context(app))
    await pilot.pause()


async def confirmed(app, pilot, key: str) -> None:
    """Press a key that asks first (s, H, T, L, D), see the question, and press it again to go ahead."""
    from gcs.console.choice_screen import ChoiceScreen

    await pilot.press(key)
    await pilot.pause()
    assert isinstance(app.screen, ChoiceScreen), f"{key} did not ask first"
    await pilot.press(key)
    await pilot.pause()
