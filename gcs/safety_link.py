"""Safety commands carried out over the links: `gcs.safety`'s decisions sent to the vehicles, each vehicle's
outcome reported (what was done, or why not: the GCS's refusal, or the vehicle's COMMAND_ACK result and the
STATUSTEXT that explains it, which the link collects).

    safety = FleetSafety(mission, links)                  # links by URL, already open
    report = await safety.command("hold", None)           # every vehicle
    report = await safety.command("disarm", "a", force=True)
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable, Iterable, Mapping
from dataclasses import replace

from gcs.safety import (
    Decision,
    Outcome,
    SafetyCommand,
    SafetyReport,
    VehicleView,
    decide,
    hold_mode,
    leaving_steps,
)
from missions.model import Mission
from vehicles.link import CommandRejected, Link, LinkError

DISARM_RETRY_S = 3.0  # a refused disarm is tried again this long (not the arm time-out's minute) before it is reported
_CANDIDATE_MODES = ("BRAKE", "LOITER", "HOLD", "RTL", "LAND")


class FleetSafety:
    """Hold / RTL / land / disarm for a mission's vehicles over open links (by URL)."""

    def __init__(
        self,
        mission: Mission,
        links: Mapping[str, Link],
        *,
        subteams: Callable[[], Mapping[str, Iterable[str]]] | None = None,
    ) -> None:
        self.mission = mission
        self.links = links
        self.subteams = subteams  # the team plan's subteams (A, AA, …) when there is one

    # -- what the vehicles are -------------------------------------------------------------------

    def _link(self, name: str) -> Link | None:
        return self.links.get(self.mission.vehicles[name].link)

    def view(self, name: str) -> VehicleView:
        v = self.mission.vehicles[name]
        link = self._link(name)
        st = link.registry.get(v.sysid) if link is not None else None
        if st is None:
            return VehicleView(name=name, kind=v.kind, heard=False)
        fw = st.firmware
        wanted = (*_CANDIDATE_MODES, *(m.upper() for m in self.mission.reactions.values()))
        modes = frozenset(m for m in wanted if fw.mode_number(v.kind, m) is not None)
        alt = st.position.relative_alt if st.position is not None else None
        return VehicleView(name=name, kind=v.kind, heard=True, armed=st.armed, mode=st.role, altitude=alt, modes=modes)

    def armed(self) -> list[str]:
        """The mission's vehicles whose last heartbeat says armed."""
        return [n for n in self.mission.vehicles if self.view(n).armed]

    def names(self, who: str | Iterable[str] | None) -> list[str]:
        """A vehicle, a subteam of the team plan, a list of either, or None (or "all") for every vehicle."""
        if who is None or who == "all":
            return list(self.mission.vehicles)
        teams = dict(self.subteams()) if self.subteams is not None else {}
        out: list[str] = []
        for n in [who] if isinstance(who, str) else list(who):
            if n in self.mission.vehicles:
                out.append(n)
            elif n in teams:
                out += sorted(teams[n])
            else:
                known = ", ".join([*self.mission.vehicles, *sorted(teams)])
                raise KeyError(f"no vehicle or subteam {n!r} (known: {known}, all)")
        return list(dict.fromkeys(out))

    def hold_mode(self, name: str) -> str:
        view = self.view(name)
        return hold_mode(view.kind, self.mission.reactions, view.modes)

    # -- doing it ----------------------------------------------------------------------------------

    def decisions(self, command: SafetyCommand, names: Iterable[str], *, force: bool = False) -> list[Decision]:
        return [decide(command, self.view(n), reactions=self.mission.reactions, force=force) for n in names]

    async def command(
        self,
        command: SafetyCommand,
        who: str | Iterable[str] | None = None,
        *,
        force: bool = False,
        why: str = "operator",
    ) -> SafetyReport:
        """Carry out `command` for `who` (KeyError for an unknown name); every vehicle at once."""
        return await self.carry_out(command, self.decisions(command, self.names(who), force=force), why=why)

    async def leave(self, names: Iterable[str], why: str, *, maybe_armed: Iterable[str] = ()) -> SafetyReport:
        """Make armed vehicles safe before the GCS stops commanding them (see `gcs.safety.leaving_steps`).

        `maybe_armed`: vehicles just asked to arm, whose heartbeat may not say so yet (it comes at 1 Hz): unless
        it says armed, they are taken as possibly armed (disarmed all the same: harmless if they are not)."""
        maybe = set(maybe_armed)

        def view(n: str) -> VehicleView:
            v = self.view(n)
            return replace(v, armed=None) if n in maybe and v.heard and v.armed is False else v

        ds = [leaving_steps(view(n), self.mission.reactions) for n in names]
        return await self.carry_out("leave", ds, why=why)

    async def carry_out(self, command: str, decisions: list[Decision], *, why: str) -> SafetyReport:
        outcomes = await asyncio.gather(*(self._one(d) for d in decisions))
        return SafetyReport(command=command, why=why, outcomes=tuple(outcomes))

    async def _one(self, d: Decision) -> Outcome:
        if d.skip is not None:
            return Outcome(vehicle=d.vehicle, command=d.command, ok=not d.refused, done=d.skip)
        link = self._link(d.vehicle)
        assert link is not None, "decide() skips a vehicle not heard on a link"
        sysid = self.mission.vehicles[d.vehicle].sysid
        done: list[str] = []
        for step in d.steps:
            try:
                if step.action == "mode":
                    assert step.mode is not None  # a mode step names its mode
                    await link.command.set_mode(sysid, step.mode)
                    done.append(f"mode {step.mode}")
                else:
                    await link.command.disarm(sysid, force=step.force, retry_for=DISARM_RETRY_S)
                    done.append("disarmed (forced)" if step.force else "disarmed")
            except LinkError as e:
                reason = e.reason if isinstance(e, CommandRejected) and e.reason else (e.result or None)
                did = f"{', '.join(done)}; then " if done else ""
                return Outcome(
                    vehicle=d.vehicle, command=d.command, ok=False, done=f"{did}{step} failed: {e}", reason=reason
                )
        note = f" — {d.note}" if d.note else ""
        return Outcome(vehicle=d.vehicle, command=d.command, ok=True, done=", ".join(done) + note)
