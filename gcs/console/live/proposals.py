"""The console's repair proposals: a repair the runner asks about, worded; the operator's answer back."""

from __future__ import annotations

import asyncio
from dataclasses import replace
from typing import Any

from gcs.console.live.wording import repair_summary
from gcs.console.model import ConsoleActionError, RepairProposal
from gcs.execution.records import Record, Repaired
from missions.repair import RepairResult
from missions.schedule import Schedule


class Proposals:
    """Mixed into LiveBackend: proposals and their answers (on the runner loop)."""

    def _resolved_proposal(self, record: Record) -> RepairProposal | None:
        """A repair solved again after its approval: the proposal as it now stands (runner thread)."""
        if not isinstance(record, Repaired):
            return None
        pid = f"r{record.id}"
        if not any(p.id == pid for p in self._state.proposals):
            return None
        snap = self.runner.snapshot() if self.runner is not None else None
        if snap is None or snap.proposal is None:
            return None
        return self._proposal(pid, snap.plan.fleet.schedule, snap.proposal)

    @staticmethod
    def _proposal(pid: str, before: Schedule, result: RepairResult) -> RepairProposal:
        return RepairProposal(
            id=pid,
            summary=repair_summary(before, result),
            tasks_changed=tuple(result.changed_tasks),
            vehicles_changed=tuple(result.changed_vehicles),
            objective_before=before.objective,
            objective_after=result.schedule.objective,
        )

    async def _decide(self, info: dict[str, Any]) -> bool:
        """The Runner asks whether to adopt a repair (runner loop): a proposal the operator answers."""
        event = info["event"]
        pid = f"r{event}"
        snap = self.runner.snapshot()
        result, before = snap.proposal, snap.plan.fleet.schedule
        proposal = RepairProposal(id=pid, summary=f"event {event}: keep the plan", status="pending")
        if result is not None:
            proposal = self._proposal(pid, before, result)
        if self._state.auto_repair:
            self._update(
                lambda s: replace(s, proposals=(*s.proposals, replace(proposal, status="approved"))).log(
                    "repair", f"repair {pid} adopted automatically: {proposal.summary}"
                )
            )
            return True
        answer = asyncio.get_running_loop().create_future()
        self._decisions[pid] = answer
        self._update(
            lambda s: replace(s, proposals=(*s.proposals, proposal)).log(
                "repair", f"repair {pid} proposed: {proposal.summary} (a approve, x reject)", "warning"
            )
        )
        return await answer

    async def _answer(self, pid: str | None, ok: bool) -> list[str]:
        """Answer one waiting proposal (None: all of them); returns the ids answered."""
        ids = [pid] if pid is not None else list(self._decisions)
        done = []
        for i in ids:
            fut = self._decisions.pop(i, None)
            if fut is None:
                raise ConsoleActionError(f"no repair {i} is waiting for a decision")
            if not fut.done():
                fut.set_result(ok)
                done.append(i)
        return done

    async def approve(self, proposal: str) -> None:
        await self._on_runner(self._answer(proposal, True))
        self._log("repair", f"repair {proposal} approved: adopting it")

    async def reject(self, proposal: str) -> tuple[str, ...]:
        async def on_loop() -> tuple[str, ...]:
            snap = self.runner.snapshot() if self.runner is not None else None
            holding = tuple(sorted(snap.halted)) if snap is not None else ()
            await self._answer(proposal, False)
            return holding

        holding = await self._on_runner(on_loop())
        self._log(
            "repair",
            f"repair {proposal} rejected: {', '.join(holding) or 'no vehicle'} keep holding, "
            "out of the plan (t RTL, l land, d disarm, n replan)",
            "warning",
        )
        return holding

    async def set_auto_repair(self, on: bool) -> None:
        self._update(
            lambda s: replace(s, auto_repair=on).log(
                "action",
                "automatic repair on: repairs are adopted at once"
                if on
                else "automatic repair off: each repair waits for a (approve) or x (reject)",
            )
        )
        if on and self._loop is not None:
            for pid in await self._on_runner(self._answer(None, True)):
                self._log("repair", f"repair {pid} approved (automatic repair)")
