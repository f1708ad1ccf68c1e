"""The controller's repair lifecycle and adjustment: a repair back, approved or rejected, failed (once more
from scratch, then everyone held), and the switch to a new plan that uploads only what changed."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import fields

from gcs.execution.active import activate, without_waypoints_of_the_moment
from gcs.execution.adjust import Adjustment, adopt, plan_record, reaction
from gcs.execution.phase import Phase, Step
from gcs.execution.records import (
    AdoptedPlan,
    ApprovalNeeded,
    Approved,
    Rejected,
    Repaired,
    RepairFailed,
    RepairIgnored,
    RunFinished,
    Warned,
)
from gcs.execution.repairing import RepairResult
from gcs.execution.signals import Action, Finished, RequestRepair
from gcs.fleetplan import prepare
from missions.model import Mission
from missions.schedule import Schedule


class RepairLifecycle:
    """Mixed into Controller: repair results in, the adjustment out."""

    def repaired(self, event: int, result: RepairResult, now: float) -> list[Action]:
        """The repair for `event` came back: adopt it (or wait for approval). Ignored once the mission has
        ended meanwhile (the operator took every vehicle out of it)."""
        if self.pending is None or self.pending.event != event or self.phase not in (Phase.REPAIRING, Phase.APPROVAL):
            return [RepairIgnored(time=now, id=event)]
        out: list[Action] = [
            Repaired(
                time=now,
                id=event,
                scratch=self.pending.scratch,
                level=result.level,
                node=result.node,
                scope_tasks=list(result.scope_tasks),
                scope_vehicles=list(result.scope_vehicles),
                changed_tasks=list(result.changed_tasks),
                changed_vehicles=list(result.changed_vehicles),
                dropped=list(result.dropped),
                seconds=round(result.seconds, 3),
                attempts=[list(a) for a in result.attempts],
                widened=[list(w) for w in result.widened],
            )
        ]
        self.pending.result = result
        if self.config.approve:
            self.move(Step.REPAIRED)
            return [*out, ApprovalNeeded(time=now, id=event)]
        return out + self._accept(now)

    def approve(self, now: float) -> list[Action]:
        if self.phase != Phase.APPROVAL or self.pending is None:
            return []
        return [Approved(time=now, id=self.pending.event), *self._accept(now)]

    def reject(self, now: float, *, abort: bool = False) -> list[Action]:
        """The operator refuses the repair: the halted vehicles keep holding in their reaction, out of the
        plan until the operator decides (hold, RTL, land, disarm, or a replan, which resumes them); with
        `abort` (nobody left to ask) they are aborted as before."""
        if self.phase != Phase.APPROVAL or self.pending is None:
            return []
        event, halted = self.pending.event, sorted(self.halted)
        self.pending = None
        self.move(Step.REJECTED)
        out: list[Action] = [
            Rejected(
                time=now,
                id=event,
                holding=[] if abort else halted,
                modes={} if abort else {v: reaction(self.mission, v) for v in halted},
            )
        ]
        return [*out, *self.abort(halted, now)] if abort else out

    def _accept(self, now: float) -> list[Action]:
        pend = self.pending
        result = pend.result
        assert result is not None, "accepting a repair that has not come back"
        self.failures.append(pend.diagnosis.failure)
        return self.adopt(
            result.schedule,
            result.mission,
            result.changed_vehicles,
            now,
            why=f"repair of event {pend.event}",
            event=pend.event,
        )

    def repair_failed(self, event: int, error: str, now: float) -> list[Action]:
        """Local repair failed: ask for a from-scratch replan once; then give up and hold everyone."""
        if self.pending is None or self.pending.event != event or self.phase != Phase.REPAIRING:
            return []
        out: list[Action] = [RepairFailed(time=now, id=event, scratch=self.pending.scratch, error=error)]
        if not self.pending.scratch:
            self.pending.scratch = True
            return [
                *out,
                RequestRepair(event=event, failure=self.pending.diagnosis.failure, state=self.execution_state(now)),
            ]
        self.pending = None
        self.move(Step.GIVE_UP)  # before the abort, so that it does not end the mission as "aborted"
        stop = self.abort(None, now)
        return [
            *out,
            *stop,
            RunFinished(time=now, status="failed", why=error),
            Finished(status="failed", why=error),
        ]

    def adopt(
        self,
        schedule: Schedule,
        mission: Mission,
        declared: Sequence[str] | None,
        now: float,
        *,
        why: str,
        event: int | None,
    ) -> list[Action]:
        """Switch to a new plan (a repair, a contingency, a branch or the operator's replan): dispatch and
        upload only the vehicles whose items changed (gcs.execution.adjust)."""
        new = activate(prepare(mission, without_waypoints_of_the_moment(schedule)), self.plan.version + 1)
        adj = adopt(
            self.plan,
            new,
            self.progress,
            visited=self.visited,
            halted=self.halted,
            paused=self.paused,
            aborted=self.aborted,
            declared=declared,
            reaction=lambda v: reaction(self.mission, v),
            now=now,
        )
        return self._apply(adj, now, why=why, event=event)

    def _apply(self, adj: Adjustment, now: float, *, why: str, event: int | None) -> list[Action]:
        p = self.progress
        self.plan = adj.plan
        self.commanded.update(adj.commanded)
        p.current.update(adj.current)
        self.on_last -= set(adj.uploaded)
        p.fired = dict(adj.fired)
        self.recompute_running()
        self.halted.clear()
        self.monitor.forget("window")
        self.pending = None
        self.move(Step.ADOPTED)
        base = plan_record(self.plan, now, why)
        rec = AdoptedPlan(
            **{f.name: getattr(base, f.name) for f in fields(base)},
            event=event,
            uploaded=list(adj.uploaded),
            resumed=list(adj.resumed),
            untouched=sorted(v for v in adj.plan.net.colours if v not in adj.uploaded),
        )
        out: list[Action] = [rec]
        if adj.outside:
            out.append(
                Warned(
                    time=now,
                    detail="items changed for vehicles outside the repair's changed_vehicles; uploaded to stay "
                    "consistent",
                    vehicles=list(adj.outside),
                )
            )
        out += adj.actions
        queued, self.queued = self.queued, []
        # a lateness was measured against the old plan's times: the monitor checks the new plan's windows
        # afresh (forget above), so only what still holds comes back
        for det in queued:
            if det.kind != "late":
                out += self._detected(det, now)
        return out
