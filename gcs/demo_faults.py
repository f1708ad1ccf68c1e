"""The paper's faults in `gcs demo`, each injected into the stub fleet when the run reaches the moment it
names (a task starting, a vehicle on the road), never on a timer a slow vehicle could miss."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, Protocol

from gcs.demo_fault_list import FAULTS, SURVEY_FAULTS
from missions.model import Mission
from missions.net import ids
from sitl_stub import faults as F
from vehicles.geo import to_local

WAYPOINT = 16  # MAV_CMD_NAV_WAYPOINT


ROAD = ("ford", "ridge")


class Injector(Protocol):
    """What the demo needs of the stub fleet (`sitl_stub.fleet.StubFleet`): a fault injected into a vehicle."""

    def inject(self, vehicle: str, fault: F.Fault, /) -> None: ...


class DemoFaults:
    """The paper's faults injected into the stub fleet (a console FaultSource); `scheduled` are injected
    by themselves at their moment (headless). A slowdown or a blocked way lasts until the GCS notices."""

    who = "the stub"

    def __init__(self, stub: Injector | None, mission: Mission, *, scheduled: Sequence[str] = ()) -> None:
        self.stub, self.mission = stub, mission
        # a survey mission has the survey's faults, any other the paper's
        self.faults = SURVEY_FAULTS if mission.surveys else FAULTS
        self.scheduled = [f for f in self.faults if f.key in scheduled]
        self.surveying: str | None = None  # the vehicle of the last survey lane flown
        self.lift: dict[tuple[str, str], Callable[[], None]] = {}  # (event kind, vehicle) -> undo, once noticed
        self.done: list[str] = []  # the keys of the faults injected, each once

    def names(self) -> tuple[str, ...]:
        return tuple(f.label for f in self.faults)

    def injected(self) -> tuple[str, ...]:
        """The faults injected already (the console's menu marks them and offers them no more)."""
        return tuple(f.label for f in self.faults if f.key in self.done)

    def inject(self, name: str, state) -> str:
        fault = next((f for f in self.faults if name in (f.key, f.label)), None)
        if fault is None:
            raise F.StubConfigError(f"no demo fault {name!r}")
        if fault.key in self.done:
            raise F.StubConfigError(f"{fault.label}: injected already")
        text = self._inject(fault.key, state)
        self.done.append(fault.key)
        return text

    def _inject(self, key: str, state) -> str:
        stub = self.stub
        assert stub is not None, "without a stub fleet a subclass injects (ArduPilotFaults)"
        schedule = state.schedule
        if key == "ir-camera":
            v = self._stereo_copter(schedule)
            stub.inject(v, F.PayloadFailure(service="cam_ir"))
            return f"{v}: IR camera fails (its payload heartbeat goes CRITICAL)"
        if key == "slow-rover":
            v = self._aligning_rover(schedule)
            stub.inject(v, F.Slow(factor=0.25))
            self.lift[("late", v)] = lambda: stub.inject(v, F.Slow(factor=1.0))
            return f"{v}: drives at a quarter of its speed"
        if key == "copter-lost":
            flying = self.surveying if self.surveying and self._kind(self.surveying) == "copter" else None
            if flying is None:
                raise F.StubConfigError("no copter has flown a survey lane yet")
            stub.inject(flying, F.LinkLoss(duration=10_000))
            v = flying
            return f"{v}: lost mid-survey (its link cut for good)"
        if key == "lost-link":
            v = self._busiest_copter(schedule, state)
            stub.inject(v, F.LinkLoss(duration=10_000))
            return f"{v}: radio link lost (it flies on, silent)"
        v, seq = self._rover_on_road(state)
        stub.inject(v, F.BlockedWay(seq=seq, short_m=15))  # lifted by the rover's next mission
        return f"{v}: the road {ROAD[0]}–{ROAD[1]} is blocked before item {seq}"

    def on_record(self, record: dict[str, Any], state) -> str | None:
        notes = []
        if record.get("type") == "survey_lane":
            self.surveying = str(record.get("vehicle"))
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
