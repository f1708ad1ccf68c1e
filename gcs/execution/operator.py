"""The operator's part of the controller: pause and resume, hold / RTL / land / disarm, abort, and a
vehicle taken out of the plan. Kept apart because it is what the runner, the console and the safety layer
call, while the controller's other parts react to the fleet."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence

from gcs.execution.monitor import Detection, DetectionKind, Monitor, Progress
from gcs.execution.phase import Course
from gcs.execution.records import Aborted, Continued, OperatorCommand, Paused, RunFinished
from gcs.execution.signals import Action, Finished, PauseVehicle, RunStatus, SetMode
from gcs.execution.stops import Stops
from missions.model import Mission

ABORT_MODE = {"copter": "RTL", "rover": "HOLD"}

NetStep = Callable[[float], list[Action]]  # a step of the controller's net at mission time `now`


class OperatorCommands:
    """What the operator asks of the execution (all sans-IO: records and actions out). It owns nothing; its
    ports: the course (phase, plan), what the controller knows (progress, the monitor's modes, stops), and
    the controller's steps: `react` to a detection, `fire_ready` what may fire, `check_finished`."""

    def __init__(
        self,
        course: Course,
        progress: Progress,
        monitor: Monitor,
        stops: Stops,
        *,
        react: Callable[[Detection, float], list[Action]],
        fire_ready: NetStep,
        check_finished: NetStep,
    ) -> None:
        self.course, self.progress, self.monitor, self.stops = course, progress, monitor, stops
        self.react, self.fire_ready, self.check_finished = react, fire_ready, check_finished

    @property
    def mission(self) -> Mission:
        return self.course.plan.fleet.mission

    def _not_flying_its_mission(self, v: str) -> str | None:
        """Why DO_PAUSE_CONTINUE makes no sense for a vehicle (ArduPilot answers MAV_RESULT_FAILED outside
        AUTO: a copter in RTL), or None when it is flying its mission."""
        if v in self.progress.lost:
            return "lost"
        mode = self.monitor.modes.get(v)
        if v in self.stops.aborted:
            return f"aborted ({mode or 'out of the mission'}): nothing to pause"
        if v in self.stops.held or (v in self.stops.halted and mode != "AUTO"):
            return f"holding in {mode or 'its reaction'}: already stopped"
        if mode is not None and mode != "AUTO":
            return f"in {mode}, not flying its mission: nothing to pause"
        return None

    def pause(self, who: str | Iterable[str] | None, now: float) -> list[Action]:
        vs, skipped = [], {}
        for v in self.course.plan.vehicles_of(who):
            why = self._not_flying_its_mission(v)
            if why is None:
                vs.append(v)
            else:
                skipped[v] = why
        self.stops.paused |= set(vs)
        for v in vs:
            self.progress.expected.pop(v, None)  # a paused vehicle may change mode (a rover holds)
        return [Paused(time=now, vehicles=vs, skipped=skipped or None)] + [PauseVehicle(vehicle=v) for v in vs]

    def resume(self, who: str | Iterable[str] | None, now: float) -> list[Action]:
        vs = [
            v for v in self.course.plan.vehicles_of(who) if v not in self.stops.aborted and v not in self.progress.lost
        ]
        held = [v for v in vs if v in self.stops.held]
        self.stops.paused -= set(vs)
        self.stops.held -= set(held)
        out: list[Action] = [Continued(time=now, vehicles=vs)]
        out += [PauseVehicle(vehicle=v, resume=True) for v in vs if v not in held]
        # an operator's hold is a mode (BRAKE, HOLD): back to AUTO, where its mission carries on
        out += [SetMode(vehicle=v, mode="AUTO", why="resume after the operator's hold") for v in held]
        return out + self.fire_ready(now)

    def operator_safety(self, vs: Sequence[str], command: str, modes: Mapping[str, str], now: float) -> list[Action]:
        """The operator holds (`modes`: the mode each is put in), returns, lands or disarms vehicles: the
        plan stops counting on them. A hold can be resumed (`resume`); RTL, land and disarm take the vehicle
        out of the mission, which ends (aborted) once no vehicle is left in it (`finish_if_all_out`)."""
        vs = [v for v in vs if v in self.mission.vehicles]
        p = self.progress
        for v in vs:
            if v in modes:
                p.expected[v] = modes[v]  # the heartbeat showing it is no surprise (not "left AUTO by itself")
            else:
                p.expected.pop(v, None)
            if command in ("hold", "goto"):  # a go-to is a hold the operator steers (gcs.execution.guided)
                self.stops.paused.add(v)
                self.stops.held.add(v)
            else:
                self.stops.aborted.add(v)
        return [OperatorCommand(time=now, command=command, vehicles=list(vs), modes=dict(modes))]

    def finish_if_all_out(self, why: str, now: float) -> list[Action]:
        """The mission ends (aborted) once every vehicle is aborted or lost: called after the operator's
        command has been carried out, so that the runner does not make the fleet safe in its middle."""
        p = self.progress
        if self.course.ended or not all(v in self.stops.aborted or v in p.lost for v in self.mission.vehicles):
            return []
        self.course.abort()
        return [
            RunFinished(time=now, status=RunStatus.ABORTED, why=why),
            Finished(status=RunStatus.ABORTED, why=why),
        ]

    def out_of_plan(self, v: str, detail: str, now: float) -> list[Action]:
        """A vehicle whose mission on board is not the plan's (an upload failed: not started, or taken out
        mid-mission): an event, diagnosed as the vehicle's loss, so that the repair plans without it and none
        of its tasks counts as done."""
        if v in self.progress.lost or v not in self.mission.vehicles:
            return []
        det = Detection(kind=DetectionKind.VEHICLE_LOST, vehicle=v, detail=detail)
        return self.react(det, now) + self.fire_ready(now) + self.check_finished(now)

    def abort(self, who: str | Iterable[str] | None, now: float, how: str | None = None) -> list[Action]:
        """RTL (or `how`, e.g. HOLD) for a vehicle, a subteam or all; the mission ends when all are aborted."""
        vs = [v for v in self.course.plan.vehicles_of(who) if v not in self.progress.lost]
        out: list[Action] = [Aborted(time=now, vehicles=vs, mode=how)]
        for v in vs:
            out.append(SetMode(vehicle=v, mode=how or ABORT_MODE[self.mission.vehicles[v].kind], why="abort"))
            self.stops.aborted.add(v)
        everyone = all(v in self.stops.aborted or v in self.progress.lost for v in self.mission.vehicles)
        if everyone and not self.course.ended:
            self.course.abort()
            out += [RunFinished(time=now, status=RunStatus.ABORTED), Finished(status=RunStatus.ABORTED)]
        return out
