"""The runner's safety edge: make armed vehicles safe as the GCS stops commanding them, the operator's
hold / RTL / land / disarm, disarming at the end."""

from __future__ import annotations

import asyncio
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from gcs.execution.controller import Controller
from gcs.execution.fleetlinks import FleetLinks
from gcs.execution.records import Disarmed, SafetyDone, Warned
from gcs.execution.signals import Action, Record
from gcs.safety import SafetyCommand, SafetyReport
from gcs.safety_link import FleetSafety
from missions.errors import ElaiaError
from vehicles.kinds import kind_of
from vehicles.link import LinkError

LEAVE_S = 45.0  # wall seconds the run gets to make the fleet safe as it ends (mode changes, disarms)


class Safekeeping:
    """Vehicles made safe: as the run ends, on the operator's command, and disarmed at the end. It owns the
    vehicles this run asked to arm (maybe armed though not heard so yet) and the fleet's safety commands
    (gcs.safety_link); its ports: the fleet's links, `record`, `dispatch`, the `controller` and the clock."""

    def __init__(
        self,
        fleet: FleetLinks,
        *,
        record: Callable[[Record], None],
        dispatch: Callable[[Sequence[Action]], None],
        controller: Callable[[], Controller | None],
        live: Callable[[], bool],
        now: Callable[[], float],
    ) -> None:
        self.fleet, self.mission = fleet, fleet.mission
        self.record, self.dispatch, self.controller, self.live, self.now = record, dispatch, controller, live, now
        self.arm_sent: set[str] = set()  # vehicles this run asked to arm
        self.safety = FleetSafety(fleet.mission, fleet.links, subteams=self._subteams)

    def _subteams(self) -> Mapping[str, Any]:
        ctrl = self.controller()
        if ctrl is None:
            return {}
        try:
            return ctrl.plan.team.subteams
        except ElaiaError:
            return {}

    async def leave(self, why: str, names: list[str] | None = None) -> SafetyReport | None:
        """Make every armed vehicle safe as the GCS stops commanding it (a flying copter RTLs, a copter on the
        ground is disarmed, a rover holds and is disarmed): no vehicle is left armed without a mission running.
        Reported as a `safety` record; bounded by LEAVE_S."""
        if names is None:
            ctrl = self.controller()
            names = [
                n
                for n in self.mission.vehicles
                if (self.fleet.armed(n) or n in self.arm_sent) and not (ctrl is not None and ctrl.unreachable(n))
            ]
        if not names:
            return None
        try:
            report = await asyncio.wait_for(self.safety.leave(names, why, maybe_armed=self.arm_sent), LEAVE_S)
        except TimeoutError:
            self.record(
                Warned(
                    time=self.now(), detail=f"making the fleet safe took over {LEAVE_S:g} s; given up", vehicles=names
                )
            )
            return None
        self.record(SafetyDone.of(self.now(), report.to_json()))
        return report

    async def command(
        self, command: SafetyCommand, who: str | list[str] | None = None, *, force: bool = False, why: str = "operator"
    ) -> SafetyReport:
        """Hold / RTL / land / disarm (gcs.safety) for a vehicle, a subteam or all, in any state of the run:
        while the mission runs the plan stops counting on those vehicles first (a hold can be resumed, the
        others take them out of the mission); KeyError for an unknown name."""
        names = self.safety.names(who)
        ctrl = self.controller()
        decisions = self.safety.decisions(command, names, force=force)
        if ctrl is not None and not (self.live() and not ctrl.course.ended):
            ctrl = None  # the mission is not running: nothing for the plan to stop counting on
        if ctrl is not None:
            modes = {d.vehicle: s.mode for d in decisions for s in d.steps if s.action == "mode" and s.mode is not None}
            acted = [d.vehicle for d in decisions if d.steps]
            if acted:
                self.dispatch(ctrl.operator.operator_safety(acted, command, modes, self.now()))
        report = await self.safety.carry_out(command, decisions, why=why)
        self.record(SafetyDone.of(self.now(), report.to_json()))
        if ctrl is not None:
            self.dispatch(ctrl.operator.finish_if_all_out(f"operator {command}", self.now()))
        return report

    async def disarm(self, names: list[str], why: str) -> None:
        """Disarm vehicles (a copter in the air is landed first), reporting each as a record."""

        def flies(n: str) -> bool:
            return kind_of(self.mission.vehicles[n].kind).flies

        async def one(n: str) -> None:
            link = self.fleet.link(n)
            sysid = self.fleet.sysid[n]
            try:
                st = link.registry.get(sysid)
                if flies(n) and st is not None and st.position is not None and st.position.relative_alt > 1.0:
                    await link.command.set_mode(sysid, "LAND")
                    return
                await link.command.disarm(sysid)
                self.record(Disarmed(time=self.now(), vehicle=n, why=why))
            except LinkError as e:
                self.record(Warned(time=self.now(), vehicle=n, detail=f"could not disarm after {why}: {e.title}: {e}"))

        await asyncio.gather(*(one(n) for n in names))
