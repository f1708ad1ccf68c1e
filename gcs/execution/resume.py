"""Carrying a run on after the GCS stopped: the controller's state as the journal keeps it, and back.

`saved_state` is what the journal saves after every step; `restore` puts a fresh controller (same plan
version) where that state says and returns what the stop may have left undone.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import replace
from typing import TYPE_CHECKING

from gcs.execution.diagnosis import diagnose
from gcs.execution.monitor import Detection, DetectionKind
from gcs.execution.phase import Phase
from gcs.execution.records import RepairRequested
from gcs.execution.repairing import ExecutionState, Pending, failure_from_json
from gcs.execution.signals import Action, RequestRepair, SetCurrent

if TYPE_CHECKING:
    from gcs.execution.controller import Controller


def state_json(state: ExecutionState) -> dict:
    """The execution state handed to a repair, for the journal (so that a repair can be replayed)."""
    return {
        "now": round(state.now, 3),
        "done": sorted(state.done),
        "running": sorted(state.running),
        "positions": {v: [round(e, 1), round(n, 1)] for v, (e, n) in state.positions.items()},
        "at_point": dict(state.at_point),
        "consumed": {v: dict(c) for v, c in state.consumed.items()},
    }


def saved_state(ctrl: Controller) -> dict:
    """What `restore` needs after a crash, JSON-ready."""
    p = ctrl.progress
    pending = None
    if ctrl.pending is not None and ctrl.phase in (Phase.REPAIRING, Phase.APPROVAL):
        f = ctrl.pending.diagnosis.failure
        pending = {
            "event": ctrl.pending.event,
            "failure": {
                k: (list(x) if isinstance(x, tuple) else x)
                for k, x in (
                    ("kind", f.kind),
                    ("vehicle", f.vehicle),
                    ("service", f.service),
                    ("task", f.task),
                    ("road", f.road),
                )
                if x is not None
            },
        }
    return {
        "version": ctrl.plan.version,
        "fired": p.fired,
        "done": sorted(p.done),
        "lost": sorted(p.lost),
        "current": p.current,
        "events": ctrl.reactions.events,
        "halted": sorted(ctrl.stops.halted),
        "pending": pending,
        "held": sorted(ctrl.stops.held),
        "aborted": sorted(ctrl.stops.aborted),
        "visited": {v: [list(x) for x in xs] for v, xs in ctrl.visited.items()},
    }


def restore(
    ctrl: Controller,
    *,
    fired: Mapping[str, float],
    done: Iterable[str],
    current: Mapping[str, int],
    lost: Iterable[str] = (),
    halted: Iterable[str] = (),
    pending: Mapping | None = None,
    now: float = 0.0,
    held: Iterable[str] = (),
    aborted: Iterable[str] = (),
) -> list[Action]:
    """Carry on from a journal: transitions fired, tasks done, each vehicle's current item.

    Returns what the crash may have left undone: the release of a vehicle still holding at a
    transition that had fired, and the repair of an event that was being repaired.
    """
    p = ctrl.progress
    held, aborted = set(held), set(aborted)
    p.fired = {t: w for t, w in fired.items() if t in ctrl.plan.net.graph}
    p.done = set(done)
    p.current = dict(current)
    p.lost = set(lost)
    ctrl.recompute_running()
    out: list[Action] = []
    for v, seq in current.items():
        t = ctrl.plan.hold_at(v, seq)
        if t is not None and t in p.fired and v not in p.lost and v not in held and v not in aborted:
            p.current[v] = seq + 1
            ctrl.commanded[v] = (seq + 1, seq)
            out.append(SetCurrent(vehicle=v, seq=seq + 1, why=f"release {t} (fired before the crash)"))
    stops = ctrl.stops
    stops.halted.clear()
    stops.halted |= set(halted) - p.lost
    # the operator's holds and RTL/land/disarm outlive a GCS crash: not released behind the operator's back
    stops.held.clear()
    stops.held |= held - p.lost
    stops.paused |= stops.held
    stops.aborted.clear()
    stops.aborted |= aborted
    if pending:
        failure = failure_from_json(pending["failure"])
        det = Detection(
            kind=DetectionKind(failure.kind),
            vehicle=failure.vehicle,
            service=failure.service,
            task=failure.task,
            road=failure.road,
        )
        diag = diagnose(ctrl.plan, p, det)
        ctrl.course.repair_requested(Pending(event=pending["event"], diagnosis=replace(diag, failure=failure)))
        state = ctrl.execution_state(now)
        out.append(RepairRequested.of(now, {"id": pending["event"], **state_json(state)}))
        out.append(RequestRepair(event=pending["event"], failure=failure, state=state))
    return out
