"""The console's repair proposals: a repair the runner asks about, worded; the operator's answer back."""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from dataclasses import replace
from typing import Any

from gcs.console.live.wording import repair_summary
from gcs.console.model import ConsoleActionError, RepairProposal
from gcs.console.state_store import StateStore
from gcs.execution.records import Record, Repaired
from gcs.execution.runner import Runner
from missions.repair import RepairResult
from missions.schedule import Schedule


class Proposals:
    """Owns the answers the runner waits for (proposal id -> future); `decide` is the Runner's `approve`."""

    def __init__(self, store: StateStore, runner: Callable[[], Runner | None]) -> None:
        self.store, self.runner = store, runner
        self._waiting: dict[str, asyncio.Future[bool]] = {}

    def resolved(self, record: Record) -> RepairProposal | None:
        """A repair solved again after its approval: the proposal as it now stands."""
        if not isinstance(record, Repaired):
            return None
        pid = f"r{record.id}"
        if not any(p.id == pid for p in self.store.state.proposals):
            return None
        runner = self.runner()
        snap = runner.snapshot() if runner is not None else None
        if snap is None or snap.proposal is None:
            return None
        return _proposal(pid, snap.plan.fleet.schedule, snap.proposal)

    async def decide(self, info: dict[str, Any]) -> bool:
        """The Runner asks whether to adopt a repair: a proposal the operator answers (or adopted at once)."""
        event = info["event"]
        pid = f"r{event}"
        runner = self.runner()
        snap = runner.snapshot() if runner is not None else None
        proposal = RepairProposal(id=pid, summary=f"event {event}: keep the plan", status="pending")
        if snap is not None and snap.proposal is not None:
            proposal = _proposal(pid, snap.plan.fleet.schedule, snap.proposal)
        if self.store.state.auto_repair:
            self.store.update(
                lambda s: replace(s, proposals=(*s.proposals, replace(proposal, status="approved"))).log(
                    "repair", f"repair {pid} adopted automatically: {proposal.summary}"
                )
            )
            return True
        answer = asyncio.get_running_loop().create_future()
        self._waiting[pid] = answer
        self.store.update(
            lambda s: replace(s, proposals=(*s.proposals, proposal)).log(
                "repair", f"repair {pid} proposed: {proposal.summary} (a approve, x reject)", "warning"
            )
        )
        return await answer

    def _answer(self, pid: str | None, ok: bool) -> list[str]:
        """Answer one waiting proposal (None: all of them); returns the ids answered."""
        ids = [pid] if pid is not None else list(self._waiting)
        done = []
        for i in ids:
            fut = self._waiting.pop(i, None)
            if fut is None:
                raise ConsoleActionError(f"no repair {i} is waiting for a decision")
            if not fut.done():
                fut.set_result(ok)
                done.append(i)
        return done

    def forget(self) -> None:
        """The run they belong to is dropped: nobody waits for these answers any more."""
        for fut in self._waiting.values():
            fut.cancel()
        self._waiting.clear()

    async def approve(self, proposal: str) -> None:
        self._answer(proposal, True)
        self.store.log("repair", f"repair {proposal} approved: adopting it")

    async def reject(self, proposal: str) -> tuple[str, ...]:
        runner = self.runner()
        snap = runner.snapshot() if runner is not None else None
        holding = tuple(sorted(snap.halted)) if snap is not None else ()
        self._answer(proposal, False)
        self.store.log(
            "repair",
            f"repair {proposal} rejected: {', '.join(holding) or 'no vehicle'} keep holding, "
            "out of the plan (t RTL, l land, d disarm, n replan)",
            "warning",
        )
        return holding

    async def set_auto_repair(self, on: bool) -> None:
        self.store.update(
            lambda s: replace(s, auto_repair=on).log(
                "action",
                "automatic repair on: repairs are adopted at once"
                if on
                else "automatic repair off: each repair waits for a (approve) or x (reject)",
            )
        )
        if on:
            for pid in self._answer(None, True):
                self.store.log("repair", f"repair {pid} approved (automatic repair)")


def _proposal(pid: str, before: Schedule, result: RepairResult) -> RepairProposal:
    return RepairProposal(
        id=pid,
        summary=repair_summary(before, result),
        tasks_changed=tuple(result.changed_tasks),
        vehicles_changed=tuple(result.changed_vehicles),
        objective_before=before.objective,
        objective_after=result.schedule.objective,
    )
