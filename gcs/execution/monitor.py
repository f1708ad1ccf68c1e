"""The monitor: turns observations and the passing of time into detections (sans-IO, no clock of its own).

One clock for the plan: windows, latencies, `grace`, `late_after` and the heartbeat time-out are mission
seconds (a vehicle, real SITL with --speedup or the stub, beats once a simulated second, so a 5 s time-out
is five missed heartbeats at every --time-scale). The link keeps one wall rule: no vehicle is lost on less
than `link_floor` wall seconds of silence (a loaded GCS may not read its sockets for that long), so above
--time-scale heartbeat_timeout/link_floor (5 by default) loss comes at link_floor × time-scale mission
seconds. `silent_after` (no transition fires for a vehicle not heard that long) stays wall seconds.

What it watches: heartbeats (link lost after `heartbeat_timeout` mission seconds; a vehicle that leaves
AUTO by itself, as ArduPilot does for a fence breach or a failsafe), payload components (their heartbeat
critical, or silent as long), blocked ways reported by STATUSTEXT, the battery against
what the rest of the plan consumes, and time-outs (the paper's way to find unidentified events): a
vehicle not arrived at a task's start by its latest start (its window, or a finished predecessor's end
plus its max_latency; with `late_after`, also the initial plan's start plus that much), a task not finished by
its latest end; each plus `grace`.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import StrEnum

from gcs.execution.active import ActivePlan
from gcs.execution.signals import BatteryLevel, ComponentStatus, Heartbeat, StatusText
from missions.net import ids

BLOCKED = re.compile(r"way blocked.*#(\d+)", re.IGNORECASE)


@dataclass(frozen=True, kw_only=True)
class MonitorConfig:
    heartbeat_timeout: float = 5.0  # mission seconds without a heartbeat: the link is lost
    link_floor: float = 1.0  # but never on fewer wall seconds than this
    time_scale: float = 1.0  # mission seconds per wall second (the run sets it from its own)
    # wall seconds without a heartbeat after which no transition fires for the vehicle (it may be gone:
    # its partners wait until it is heard again or declared lost); at most heartbeat_timeout
    silent_after: float = 2.0
    grace: float = 2.0  # mission seconds past a window before it counts as missed
    late_after: float | None = None  # also late: not at a task's start this long after its planned time
    # (on the initial plan only; after a repair, windows and latencies)

    def link_timeout(self) -> float:
        """Wall seconds of silence after which a vehicle (or a payload component) is lost."""
        return max(self.heartbeat_timeout / self.time_scale, self.link_floor)


class DetectionKind(StrEnum):
    """What the monitor detects: each but VEHICLE_BACK is also a missions.repair FailureKind (a `str`, so the
    records and a Failure carry it as the plain string)."""

    VEHICLE_LOST = "vehicle_lost"
    SERVICE_LOST = "service_lost"
    LATE = "late"
    ROAD_BLOCKED = "road_blocked"
    BATTERY_LOW = "battery_low"
    VEHICLE_BACK = "vehicle_back"  # a lost vehicle heard again: said, not diagnosed


@dataclass(frozen=True, kw_only=True)
class Detection:
    """Something the plan did not expect."""

    kind: DetectionKind
    vehicle: str | None = None
    service: str | None = None
    task: str | None = None
    road: tuple[str, str] | None = None
    detail: str = ""

    def __post_init__(self) -> None:
        # a plain word is taken (a journal's, a test's) and a word outside the vocabulary refused here
        object.__setattr__(self, "kind", DetectionKind(self.kind))


@dataclass
class Progress:
    """What the controller knows of the execution, shared with the monitor (mutated by the controller)."""

    current: dict[str, int] = field(default_factory=dict)  # vehicle -> current seq
    fired: dict[str, float] = field(default_factory=dict)  # transition -> mission time it fired
    done: set[str] = field(default_factory=set)
    running: dict[str, float] = field(default_factory=dict)  # task -> time it started
    lost: set[str] = field(default_factory=set)
    expected: dict[str, str] = field(default_factory=dict)  # vehicle -> the mode the GCS keeps it in
    battery: dict[str, float] = field(default_factory=dict)
    positions: dict[str, tuple[float, float]] = field(default_factory=dict)
    photos: dict[str, set[str]] = field(default_factory=dict)  # task -> vehicles whose photo for it came
    # task -> mission time its end fired while a photo it needs had not come (gcs.execution.evidence)
    unproven: dict[str, float] = field(default_factory=dict)


class Monitor:
    """Detections from observations (`observe`) and from time (`tick`); each is reported once."""

    def __init__(self, config: MonitorConfig | None = None) -> None:
        self.config = config or MonitorConfig()
        self.heard: dict[str, float] = {}
        self.components: dict[tuple[str, str], float] = {}
        self.reported: set[tuple] = set()
        self.modes: dict[str, str | None] = {}  # the mode of each vehicle's last heartbeat
        self.said: dict[str, str] = {}  # the last STATUSTEXT of each vehicle
        self.left_auto: dict[str, int] = {}

    def _once(self, key: tuple, det: Detection) -> list[Detection]:
        if key in self.reported:
            return []
        self.reported.add(key)
        return [det]

    def forget(self, key_prefix: str) -> None:
        """Allow a kind of detection to be reported again (e.g. windows after a new plan)."""
        self.reported = {k for k in self.reported if k[0] != key_prefix}

    def silent(self, vehicle: str, wall: float | None) -> bool:
        """Not heard for longer than `silent_after` (or the heartbeat time-out) at wall time `wall`."""
        last = self.heard.get(vehicle)
        if last is None or wall is None:
            return False
        return wall - last > min(self.config.silent_after, self.config.link_timeout())

    def observe(self, obs, plan: ActivePlan, progress: Progress) -> list[Detection]:
        match obs:
            case Heartbeat(vehicle=v, wall=w, mode=mode):
                back = v in progress.lost and ("lost", v) in self.reported  # silent, now heard again
                self.heard[v] = w
                if back:
                    self.reported.discard(("lost", v))
                    return [Detection(kind=DetectionKind.VEHICLE_BACK, vehicle=v, detail="heartbeat again")]
                before, self.modes[v] = self.modes.get(v), mode
                lost = v in progress.lost  # e.g. just now, as it disarmed: one event, not two
                if mode and before == "AUTO" and mode != "AUTO" and progress.expected.get(v) == "AUTO" and not lost:
                    return self._left_auto(v, mode, plan, progress)
            case ComponentStatus(vehicle=v, service=s, ok=ok, wall=w):
                self.components[(v, s)] = w
                if not ok:
                    return self._once(
                        ("service", v, s),
                        Detection(
                            kind=DetectionKind.SERVICE_LOST,
                            vehicle=v,
                            service=s,
                            detail=f"{s} component reports critical",
                        ),
                    )
            case StatusText(vehicle=v, text=text):
                self.said[v] = text.strip()
                m = BLOCKED.search(text)
                if m:
                    seq = int(m.group(1))
                    road = road_of(plan, v, seq)
                    return self._once(
                        ("blocked", v, seq),
                        Detection(kind=DetectionKind.ROAD_BLOCKED, vehicle=v, road=road, detail=text.strip()),
                    )
            case BatteryLevel(vehicle=v, remaining=pct):
                need = remaining_consumption(plan, progress, v).get("battery")
                cap = (
                    plan.fleet.mission.vehicles[v].consumables.get("battery")
                    if v in plan.fleet.mission.vehicles
                    else None
                )
                if need is not None and cap and pct / 100.0 * cap < need:
                    return self._once(
                        ("battery", v),
                        Detection(
                            kind=DetectionKind.BATTERY_LOW,
                            vehicle=v,
                            detail=f"{pct:.0f}% left ({pct / 100 * cap:.0f}), the plan needs {need:.0f}",
                        ),
                    )
        return []

    def disarmed(self, v: str, detail: str) -> list[Detection]:
        """A vehicle disarmed while it flies its mission (the controller knows when it should): lost to the plan."""
        said = f" (it said: {self.said[v]!r})" if v in self.said else ""
        return self._once(("disarmed", v), Detection(kind=DetectionKind.VEHICLE_LOST, vehicle=v, detail=detail + said))

    def _left_auto(self, v: str, mode: str, plan: ActivePlan, progress: Progress) -> list[Detection]:
        """A vehicle left AUTO without the GCS asking: it no longer flies its plan. A rover stopped on a
        road leg (ArduPilot's fence or avoidance reacting to an obstacle) has found that road blocked; any
        other vehicle is out of the plan, as if lost."""
        n = self.left_auto[v] = self.left_auto.get(v, 0) + 1
        said = f" (it said: {self.said[v]!r})" if v in self.said else ""
        detail = f"left AUTO for {mode} by itself{said}"
        kind = plan.fleet.mission.vehicles[v].kind if v in plan.fleet.mission.vehicles else ""
        road = road_of(plan, v, progress.current.get(v, -1)) if kind == "rover" else None
        if road is not None:
            return self._once(
                ("left_auto", v, n), Detection(kind=DetectionKind.ROAD_BLOCKED, vehicle=v, road=road, detail=detail)
            )
        return self._once(("left_auto", v, n), Detection(kind=DetectionKind.VEHICLE_LOST, vehicle=v, detail=detail))

    def tick(self, now: float, wall: float, plan: ActivePlan, progress: Progress) -> list[Detection]:
        out: list[Detection] = []
        timeout, scale = self.config.link_timeout(), self.config.time_scale
        gone: set[str] = set()  # lost in this tick: progress.lost is the controller's, updated after it
        for v, last in self.heard.items():
            if wall - last > timeout and v not in progress.lost:
                gone.add(v)
                out += self._once(
                    ("lost", v),
                    Detection(
                        kind=DetectionKind.VEHICLE_LOST,
                        vehicle=v,
                        detail=f"no heartbeat for {(wall - last) * scale:.1f} mission s ({wall - last:.1f} s wall clock; "
                        f"time-out {timeout * scale:g} mission s)",
                    ),
                )
        for (v, s), last in self.components.items():
            # a vehicle's own silence comes before its components': when the autopilot stopped too (killed,
            # out of range), what is gone is the vehicle (a `vehicle_lost` once its own time-out passes)
            if wall - last > timeout and v not in progress.lost and v not in gone and not self.silent(v, wall):
                out += self._once(
                    ("service", v, s),
                    Detection(
                        kind=DetectionKind.SERVICE_LOST,
                        vehicle=v,
                        service=s,
                        detail=f"{s} component silent {(wall - last) * scale:.1f} mission s ({wall - last:.1f} s wall clock)",
                    ),
                )
        out += self._windows(now, plan, progress)
        out += self._evidence(now, plan, progress)
        return out

    def _evidence(self, now: float, plan: ActivePlan, progress: Progress) -> list[Detection]:
        """A task ended without a photo it needs, and its window (or, without one, `grace` after its end) is
        over: the camera did not work (CAM1_TYPE unset, a camera that took nothing), a `service_lost`."""
        out: list[Detection] = []
        g = self.config.grace
        for task, ended in sorted(progress.unproven.items()):
            spec = plan.fleet.mission.tasks.get(task)
            w = spec.window.end if spec is not None else None
            deadline = max(ended, w[1]) if w is not None else ended
            if now <= deadline + g:
                continue
            got = progress.photos.get(task, set())
            for v, service in sorted(plan.photos.get(task, {}).items()):
                if v in got or v in progress.lost:
                    continue
                out += self._once(
                    ("evidence", task, v),
                    Detection(
                        kind=DetectionKind.SERVICE_LOST,
                        vehicle=v,
                        service=service,
                        task=task,
                        detail=f"no photo from {v} for {task} by {deadline + g:g} s (now {now:.0f} s): no "
                        "CAMERA_FEEDBACK, CAMERA_TRIGGER or CAMERA_IMAGE_CAPTURED",
                    ),
                )
        return out

    def _windows(self, now: float, plan: ActivePlan, progress: Progress) -> list[Detection]:
        out: list[Detection] = []
        net, mission = plan.net, plan.fleet.mission
        g = self.config.grace
        for t in net.transitions:
            if t in progress.fired:
                continue
            starting = plan.tasks_in(net.post(t))
            ending = plan.tasks_in(net.pre(t))
            missing = sorted(
                v
                for v in net.transition(t).agents
                if v not in progress.lost and progress.current.get(v) != plan.holds.get(v, {}).get(t)
            )
            if not missing:
                continue
            for task in sorted(starting):
                latest = latest_start(plan, progress, task)
                # the soft time-out is on the plan the vehicles set out with: a repaired plan's times start
                # from where the vehicles were when the repair began, so only hard bounds count after one
                if self.config.late_after is not None and plan.version == 1:
                    planned = net.transition(t).time + self.config.late_after - g
                    latest = planned if latest is None else min(latest, planned)
                if latest is not None and now > latest + g:
                    out += self._once(
                        ("window", task, "start"),
                        Detection(
                            kind=DetectionKind.LATE,
                            vehicle=missing[0],
                            task=task,
                            detail=f"{', '.join(missing)} not at the start of {task} by {latest:g} s (now {now:.0f} s)",
                        ),
                    )
            for task in sorted(ending):
                w = mission.tasks[task].window.end if task in mission.tasks else None
                if w is not None and now > w[1] + g:
                    out += self._once(
                        ("window", task, "end"),
                        Detection(
                            kind=DetectionKind.LATE,
                            vehicle=missing[0],
                            task=task,
                            detail=f"{task} not finished by {w[1]:g} s (now {now:.0f} s): {', '.join(missing)} not done",
                        ),
                    )
        return out


def latest_start(plan: ActivePlan, progress: Progress, task: str) -> float | None:
    """The latest start of a task: its window, and the latency after each finished predecessor."""
    mission = plan.fleet.mission
    t = mission.tasks.get(task)
    if t is None:
        return None
    bounds = []
    if t.window.start is not None:
        bounds.append(t.window.start[1])
    for pred in t.after:
        p = mission.tasks.get(pred)
        if p is not None and p.max_latency is not None and pred in progress.done:
            ended = _ended_at(plan, progress, pred)
            if ended is not None:
                bounds.append(ended + p.max_latency)
    return min(bounds) if bounds else None


def _ended_at(plan: ActivePlan, progress: Progress, task: str) -> float | None:
    net = plan.net
    for t, when in progress.fired.items():
        if t in net.graph and any(net.place(p).task == task for p in net.pre(t)):
            return when
    return None


def road_of(plan: ActivePlan, vehicle: str, seq: int) -> tuple[str, str] | None:
    """The road (two point names) a vehicle drives to reach item `seq` of its transit."""
    items = plan.items.get(vehicle, ())
    ref = items[seq].ref if 0 <= seq < len(items) else None
    if not ref or not ids.is_place(ref):
        return None
    if ref not in plan.net.graph:
        return None
    path = plan.net.place(ref).path
    k = sum(1 for it in items[:seq] if it.ref == ref and it.command == items[seq].command)
    if k + 1 >= len(path):
        return None
    return (path[k], path[k + 1])


def remaining_consumption(plan: ActivePlan, progress: Progress, vehicle: str) -> Mapping[str, float]:
    """Consumables the vehicle's unfinished tasks still use, per the recipes the plan chose."""
    mission = plan.fleet.mission
    out: dict[str, float] = {}
    for st in plan.fleet.schedule.tasks:
        if vehicle not in st.agents or st.task in progress.done:
            continue
        recipe = mission.tasks[st.task].recipe(st.recipe)
        for k, n in recipe.consumes.items():
            out[k] = out.get(k, 0.0) + n
    return out
