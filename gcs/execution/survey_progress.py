"""What the vehicles report of each survey: the lanes flown (MISSION_ITEM_REACHED of a lane's last
waypoint) and the photos taken (ArduPilot's CAMERA_FEEDBACK with its position, PX4's CAMERA_TRIGGER at the
vehicle's last reported position), and the share of the area less holes their footprints cover.

Lanes are known by their ends' coordinates in the plan being executed, so a repaired plan's re-numbered
items and its re-split lanes are followed without an index of its own."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from math import hypot

from shapely.geometry import LineString, Point

from gcs.execution.records.survey import SurveyLaneFlown, SurveyReported
from missions.model import Mission
from missions.schedule import Schedule
from missions.survey.coverage import covered_fraction
from missions.survey.pieces import layout_of
from missions.survey.runs import survey_plans
from vehicles.geo import to_latlon, to_local
from vehicles.items import MissionItem

Lane = tuple[tuple[float, float], tuple[float, float]]
REACH = 2.0  # metres between an item's position and a lane's end for the item to be that lane's end


@dataclass(frozen=True, kw_only=True)
class Photo:
    """A photo a vehicle reported, local E/N, and the lane it was taken on (None: off every lane)."""

    vehicle: str
    east: float
    north: float
    task: str | None
    lane: Lane | None


@dataclass(kw_only=True)
class SurveyState:
    """One survey task: the lanes flown and those of the plan being executed, and the photos on them."""

    lanes: dict[Lane, str] = field(default_factory=dict)  # lanes flown, and the latest plan's -> their vehicle
    flown: set[Lane] = field(default_factory=set)
    photos: list[Photo] = field(default_factory=list)


class SurveyProgress:
    """Progress of each survey from the frames the vehicles send. Its ports: `plan` (the schedule and items
    being executed), `record` and `now`; it owns what was flown and photographed."""

    def __init__(
        self,
        mission: Mission,
        plan: Callable[[], tuple[Schedule, Mapping[str, tuple[MissionItem, ...]]] | None],
        record: Callable[[SurveyLaneFlown | SurveyReported], None],
        now: Callable[[], float],
    ) -> None:
        self.mission, self.plan, self.record, self.now = mission, plan, record, now
        self.surveys: dict[str, SurveyState] = {t: SurveyState() for t in mission.surveys}
        self.position: dict[str, tuple[float, float]] = {}
        self._seen: object = None  # the schedule the lanes were last read from

    @property
    def active(self) -> bool:
        return bool(self.surveys)

    def saw(self, vehicle: str, kind: str, msg: object) -> None:
        """A frame from a vehicle's autopilot (GLOBAL_POSITION_INT, MISSION_ITEM_REACHED, CAMERA_FEEDBACK,
        CAMERA_TRIGGER); other kinds are ignored."""
        if not self.surveys:
            return
        o = self.mission.origin
        if kind == "GLOBAL_POSITION_INT":
            self.position[vehicle] = to_local(o.lat, o.lon, msg.lat / 1e7, msg.lon / 1e7)  # type: ignore[attr-defined]
        elif kind == "MISSION_ITEM_REACHED":
            self._reached(vehicle, msg.seq)  # type: ignore[attr-defined]
        elif kind == "CAMERA_FEEDBACK":
            self._photo(vehicle, to_local(o.lat, o.lon, msg.lat / 1e7, msg.lng / 1e7))  # type: ignore[attr-defined]
        elif kind == "CAMERA_TRIGGER" and vehicle in self.position:
            self._photo(vehicle, self.position[vehicle])

    def _refresh(self) -> Mapping[str, tuple[MissionItem, ...]]:
        """The current plan's lanes added (a repaired plan's re-split lanes belong to their new vehicle)."""
        got = self.plan()
        if got is None:
            return {}
        schedule, items = got
        if schedule is not self._seen:
            self._seen = schedule
            # a repaired schedule may come without its surveys worked out: they follow from its tasks
            surveys = schedule.surveys or survey_plans(self.mission, schedule.tasks)
            for s in surveys:
                state = self.surveys.setdefault(s.task, SurveyState())
                # the lanes flown stay; those not flown are the new plan's (a lost vehicle's go to others)
                kept = {lane: who for lane, who in state.lanes.items() if lane in state.flown}
                state.lanes = kept | {lane: run.vehicle for run in s.runs for lane in run.lanes if lane not in kept}
        return items

    def _reached(self, vehicle: str, seq: int) -> None:
        items = self._refresh().get(vehicle, ())
        if not 0 <= seq < len(items):
            return
        o = self.mission.origin
        at = to_local(o.lat, o.lon, items[seq].x, items[seq].y)
        for task, state in self.surveys.items():
            for lane, who in state.lanes.items():
                if (
                    who == vehicle
                    and lane not in state.flown
                    and hypot(at[0] - lane[1][0], at[1] - lane[1][1]) <= REACH
                ):
                    state.flown.add(lane)
                    on = sum(1 for p in state.photos if p.lane == lane and p.vehicle == vehicle)
                    self.record(
                        SurveyLaneFlown(
                            time=self.now(),
                            task=task,
                            vehicle=vehicle,
                            lane=[list(lane[0]), list(lane[1])],
                            photos=on,
                            flown=len(state.flown),
                            lanes=len(state.lanes),
                        )
                    )
                    return

    def _photo(self, vehicle: str, at: tuple[float, float]) -> None:
        """The photo goes to the nearest lane of the vehicle's (within half the widest footprint), else to
        no lane (a photo of a point task)."""
        self._refresh()
        best: tuple[float, str, Lane] | None = None
        for task, state in self.surveys.items():
            for lane in state.lanes:
                d = LineString(lane).distance(Point(at))
                if best is None or d < best[0]:
                    best = (d, task, lane)
        if best is not None and best[0] <= self._reach(best[1]):
            self.surveys[best[1]].photos.append(
                Photo(vehicle=vehicle, east=at[0], north=at[1], task=best[1], lane=best[2])
            )

    def _reach(self, task: str) -> float:
        return max(max(f.footprint.across, f.footprint.along) for f in layout_of(self.mission, task).flyers) / 2

    def covered(self, task: str) -> float:
        """The share of the task's area less holes the reported photos' footprints cover, each photo turned
        along its lane and sized by its vehicle's footprint."""
        state, layout = self.surveys[task], layout_of(self.mission, task)
        shots = []
        for p in state.photos:
            assert p.lane is not None
            (e0, n0), (e1, n1) = p.lane
            length = hypot(e1 - e0, n1 - n0) or 1.0
            f = layout.flyer(p.vehicle).footprint if any(x.name == p.vehicle for x in layout.flyers) else None
            if f is not None:
                shots.append(((p.east, p.north, (e1 - e0) / length, (n1 - n0) / length), f))
        return covered_fraction(layout.area, shots) if shots else 0.0

    def report(self) -> list[SurveyReported]:
        """Each survey as the vehicles reported it (recorded once the run ends)."""
        o = self.mission.origin
        out = []
        for task, state in self.surveys.items():
            photos: dict[str, list[list[float]]] = {}
            for p in state.photos:
                lat, lon = to_latlon(o.lat, o.lon, p.east, p.north)
                photos.setdefault(p.vehicle, []).append([round(lat, 7), round(lon, 7)])
            out.append(
                SurveyReported(
                    time=self.now(),
                    task=task,
                    flown=len(state.flown),
                    lanes=len(state.lanes),
                    photos=photos,
                    covered=round(self.covered(task), 6),
                )
            )
        return out
