"""What the execution controller is fed (observations) and what it asks for (actions): plain values.

Times: `now` is mission time (seconds since the mission started, already scaled by --time-scale);
`wall` is the monotonic wall clock, used only for link-level timeouts (heartbeats).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import Any

from gcs.execution.records import Record
from vehicles.items import MissionItem

# -- observations --------------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class Heartbeat:
    """The vehicle's autopilot was heard at `wall`."""

    vehicle: str
    wall: float
    mode: str | None = None
    armed: bool | None = None


@dataclass(frozen=True, kw_only=True)
class MissionCurrent:
    """MISSION_CURRENT: the item the vehicle is executing (a hold item: it has arrived there);
    `complete`: its mission_state says the mission is over (ArduPilot Rover at its last item)."""

    vehicle: str
    seq: int
    complete: bool = False


@dataclass(frozen=True, kw_only=True)
class ModeCommanded:
    """The GCS is about to switch the vehicle to `mode` (so the vehicle's next heartbeat is no surprise)."""

    vehicle: str
    mode: str


@dataclass(frozen=True, kw_only=True)
class ItemReached:
    """MISSION_ITEM_REACHED."""

    vehicle: str
    seq: int


@dataclass(frozen=True, kw_only=True)
class ComponentStatus:
    """A payload component's own heartbeat (ok False: MAV_STATE_CRITICAL or worse)."""

    vehicle: str
    service: str
    ok: bool
    wall: float


@dataclass(frozen=True, kw_only=True)
class SensorsHealth:
    """SYS_STATUS: every enabled sensor healthy or not."""

    vehicle: str
    healthy: bool


@dataclass(frozen=True, kw_only=True)
class StatusText:
    vehicle: str
    text: str


@dataclass(frozen=True, kw_only=True)
class BatteryLevel:
    """SYS_STATUS (or BATTERY_STATUS, battery 0) battery_remaining, percent."""

    vehicle: str
    remaining: float


@dataclass(frozen=True, kw_only=True)
class PositionFix:
    """Where the vehicle is, metres east/north of the mission origin."""

    vehicle: str
    east: float
    north: float


@dataclass(frozen=True, kw_only=True)
class Outcome:
    """A predicted event's outcome was observed (the plan holds a choice branch for it)."""

    event: str


@dataclass(frozen=True, kw_only=True)
class ActionFailed:
    """An action sent to a vehicle failed on the wire (the runner's report)."""

    vehicle: str
    action: str
    error: str


@dataclass(frozen=True, kw_only=True)
class CurrentSet:
    """The vehicle acknowledged a set-current: its MISSION_CURRENT reports are fresh from now on."""

    vehicle: str
    seq: int


@dataclass(frozen=True, kw_only=True)
class PhotoTaken:
    """A camera of the vehicle reports a picture taken (CAMERA_FEEDBACK, CAMERA_TRIGGER, CAMERA_IMAGE_CAPTURED):
    the evidence a photo task is done (gcs.execution.evidence)."""

    vehicle: str
    message: str
    service: str | None = None  # the camera component's service, when a component sent it


Observation = (
    Heartbeat
    | PhotoTaken
    | MissionCurrent
    | ModeCommanded
    | ItemReached
    | ComponentStatus
    | SensorsHealth
    | StatusText
    | BatteryLevel
    | PositionFix
    | Outcome
    | ActionFailed
    | CurrentSet
)

# -- actions --------------------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class SetCurrent:
    """MISSION_SET_CURRENT: release a held vehicle, or start it from a new item after a repair."""

    vehicle: str
    seq: int
    why: str = ""


@dataclass(frozen=True, kw_only=True)
class SetMode:
    vehicle: str
    mode: str
    why: str = ""


@dataclass(frozen=True, kw_only=True)
class PauseVehicle:
    """MAV_CMD_DO_PAUSE_CONTINUE: pause (resume False) or continue (resume True)."""

    vehicle: str
    resume: bool = False


@dataclass(frozen=True, kw_only=True)
class Upload:
    """Write items to a vehicle: the whole mission, or (partial) items[0].seq..items[-1].seq only."""

    vehicle: str
    items: tuple[MissionItem, ...]
    partial: bool
    version: int
    digest: str  # of the vehicle's whole new mission, for the journal


@dataclass(frozen=True, kw_only=True)
class RequestRepair:
    """Run missions.repair off the event loop and hand the result to `Controller.repaired`."""

    event: int
    failure: Any  # missions.repair.Failure
    state: Any  # missions.repair.ExecutionState


@dataclass(frozen=True, kw_only=True)
class Finished:
    status: RunStatus  # complete | aborted | failed
    why: str = ""


class RunStatus(StrEnum):
    """How a run ended (`Runner.run()`'s value, the `finished` record's status): a `str`, as the JSON says it."""

    COMPLETE = "complete"
    ABORTED = "aborted"
    FAILED = "failed"
    INTERRUPTED = "interrupted"  # SIGINT, SIGTERM: the armed vehicles made safe
    START_FAILED = "start_failed"  # the run did not get every vehicle started


# Record: a line for the journal and the output (gcs.execution.records, one class per kind)
VehicleAction = SetCurrent | SetMode | PauseVehicle | Upload  # what a vehicle's worker queue carries
Action = VehicleAction | RequestRepair | Record | Finished
