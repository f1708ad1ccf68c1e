"""The runner's repair lifecycle: solve off the loop, ask for approval, solve again when the approval was
slow, and the operator's replan."""

from __future__ import annotations

import asyncio
import inspect
from collections.abc import Callable, Sequence

from gcs.execution import repairing
from gcs.execution.controller import Controller
from gcs.execution.diagnosis import operator_failure
from gcs.execution.phase import Phase
from gcs.execution.records import RepairResolved, ReplanFailed, ReplanRequested, Warned
from gcs.execution.runconfig import Approver
from gcs.execution.signals import Action, Record, RequestRepair
from missions.errors import ElaiaError
from missions.planner import PlannerConfig
from missions.repair import RepairPolicy

STALE_APPROVAL_S = 1.0  # mission seconds an approval may take before the approved repair is solved again
MEASURE_WAIT_S = 5.0  # wall seconds a repair waits for the batteries not reported yet (SYS_STATUS comes at 1 Hz)
MEASURE_POLL_S = 0.05


class RepairLoop:
    """Repairs solved in a thread (CP-SAT releases the GIL: the run's loop goes on), approvals, the
    operator's replan. It owns the solver's settings; its ports: the `controller`, `dispatch` its actions,
    `record`, the clock and `approve` (None: nobody to ask)."""

    def __init__(
        self,
        planner: PlannerConfig,
        policy: RepairPolicy,
        *,
        controller: Callable[[], Controller | None],
        dispatch: Callable[[Sequence[Action]], None],
        record: Callable[[Record], None],
        now: Callable[[], float],
        approve: Approver | None,
    ) -> None:
        self.planner, self.policy = planner, policy
        self.controller, self.dispatch, self.record, self.now = controller, dispatch, record, now
        self.approve_fn = approve

    def _ctrl(self) -> Controller:
        ctrl = self.controller()
        assert ctrl is not None, "a repair before the controller"
        return ctrl

    async def _solve_repair(
        self, ctrl: Controller, failure, state, *, scratch: bool | None = None
    ) -> repairing.RepairResult:
        """missions.repair off the loop: a local repair climbing the team plan, or from scratch (`scratch`;
        None: as the pending repair says)."""
        if scratch is None:
            scratch = ctrl.pending is not None and ctrl.pending.scratch
        mission, schedule = ctrl.mission, ctrl.plan.fleet.schedule
        if scratch:
            return await asyncio.to_thread(
                repairing.replan_from_scratch, mission, schedule, failure, state, self.planner
            )
        return await asyncio.to_thread(
            repairing.repair,
            mission,
            schedule,
            ctrl.plan.team,
            failure,
            state,
            self.planner,
            policy=self.policy,
        )

    async def _measured(self, ctrl: Controller, req: RequestRepair) -> repairing.ExecutionState:
        """The state the repair starts from, once every vehicle's battery is measured: a vehicle not heard of yet
        would be planned with the mission file's full battery (a copter at 96 % given 100 units). Waits at most
        MEASURE_WAIT_S wall seconds, then plans with what is known and says which batteries it did not know."""
        if not ctrl.unmeasured():
            return req.state
        loop = asyncio.get_running_loop()
        deadline = loop.time() + MEASURE_WAIT_S
        while ctrl.unmeasured() and loop.time() < deadline:
            await asyncio.sleep(MEASURE_POLL_S)
        missing = ctrl.unmeasured()
        if missing:
            self.record(
                Warned(
                    time=self.now(),
                    detail=f"repair {req.event}: no battery reported within {MEASURE_WAIT_S:g} s; planned with the "
                    "mission file's battery for these vehicles",
                    vehicles=missing,
                )
            )
        return ctrl.execution_state(self.now())

    async def repair(self, req: RequestRepair) -> None:
        ctrl = self._ctrl()
        state = await self._measured(ctrl, req)
        try:
            result = await self._solve_repair(ctrl, req.failure, state)
        except ElaiaError as e:
            self.dispatch(ctrl.repairs.repair_failed(req.event, f"{e.title}: {e}", self.now()))
            return
        except Exception as e:  # a bug in the solve must not kill the run's task silently
            self.dispatch(ctrl.repairs.repair_failed(req.event, f"repair raised {type(e).__name__}: {e}", self.now()))
            return
        self.dispatch(ctrl.repairs.repaired(req.event, result, self.now()))
        if ctrl.phase == Phase.APPROVAL:
            proposed = self.now()
            answer = await self._ask_approval(req.event)
            ok = answer is True
            if ok and ctrl.phase == Phase.APPROVAL and self.now() - proposed > STALE_APPROVAL_S:
                await self._resolve_approved(ctrl, req, proposed)
            # a rejection keeps the halted vehicles holding for the operator to decide; "abort" (nobody is
            # left to ask) aborts them
            self.dispatch(
                ctrl.repairs.approve(self.now()) if ok else ctrl.repairs.reject(self.now(), abort=answer == "abort")
            )

    async def _resolve_approved(self, ctrl: Controller, req: RequestRepair, proposed: float) -> None:
        """The operator took a while: the vehicles that were not halted have moved on, so solve the approved
        repair again from where the execution is now (the earlier result stands if this one fails)."""
        waited = self.now() - proposed
        state = ctrl.execution_state(self.now())
        try:
            result = await self._solve_repair(ctrl, req.failure, state)
        except ElaiaError as e:
            self.record(
                Warned(
                    time=self.now(),
                    detail=f"repair {req.event} not re-solved after the approval ({e.title}: {e}); adopting it as proposed",
                )
            )
            return
        if ctrl.phase != Phase.APPROVAL or ctrl.pending is None or ctrl.pending.event != req.event:
            return
        self.record(RepairResolved(time=self.now(), id=req.event, waited=round(waited, 1)))
        self.dispatch(ctrl.repairs.repaired(req.event, result, self.now()))

    async def _ask_approval(self, event: int) -> bool | str:
        """True to adopt the repair, False to reject it (the halted vehicles keep holding), "abort" to reject
        it and abort them."""
        if self.approve_fn is None:
            return "abort"  # approval asked for, and nobody to ask: the halted vehicles are not left holding
        answer = self.approve_fn({"event": event})
        if inspect.isawaitable(answer):
            answer = await answer
        return answer if answer == "abort" else bool(answer)

    async def replan(self, why: str = "operator replan", who: str | list[str] | None = None) -> bool:
        """Re-plan from where the execution is what the operator names (tasks, vehicles, subteams: a local
        repair from the lowest team-plan node holding them) or (None) every unfinished task with every vehicle,
        and adopt it (uploading to the vehicles whose items change). False when a repair is under way instead
        or nothing named is left to do; KeyError for an unknown name."""
        ctrl = self.controller()
        if ctrl is None or ctrl.phase != Phase.EXECUTING:
            return False
        state = ctrl.execution_state(self.now())
        failure = operator_failure(ctrl.plan, ctrl.progress, who)  # nothing failed: the operator asks
        if set(ctrl.mission.tasks) <= state.done or (who is not None and not failure.scope):
            return False
        self.record(ReplanRequested(time=self.now(), why=why, scope=list(failure.scope) if who is not None else None))
        try:
            result = await self._solve_repair(ctrl, failure, state, scratch=who is None)
        except ElaiaError as e:
            self.record(ReplanFailed(time=self.now(), why=why, error=f"{e.title}: {e}"))
            return True
        if ctrl.phase != Phase.EXECUTING:  # an event arrived while solving: its repair wins
            self.record(
                ReplanFailed(
                    time=self.now(), why=why, error="an event arrived while re-planning; its repair goes first"
                )
            )
            return True
        # the controller's adjustment step (dispatch, upload only what changed), as after a repair
        self.dispatch(
            ctrl.adopt(result.schedule, result.mission, result.changed_vehicles, self.now(), why=why, event=None)
        )
        return True
