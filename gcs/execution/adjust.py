"""The adjustment step (paper, figure 10): from the plan being executed to a new version of it.

Pure: given the old and the new plan and what has been executed, `adopt` says which vehicles get new
items (a partial upload when the mission keeps its length), where each is dispatched, which
transitions count as fired in the new plan, and who holds while a whole new mission is uploaded.
"""

from __future__ import annotations

from collections.abc import Callable, Collection, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Protocol

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.execution.active import ActivePlan, digest, first_difference
from gcs.execution.firing import EPS
from gcs.execution.monitor import Progress
from gcs.execution.records import PlanRecord
from gcs.execution.signals import Action, SetCurrent, SetMode, Upload
from missions.model import Mission
from missions.net import ids
from missions.repair import Failure, RepairResult
from missions.schedule import Schedule
from vehicles.items import MissionItem

DEFAULT_REACTION = {"copter": "BRAKE", "rover": "HOLD"}
WAIT = mavlink.MAV_CMD_NAV_LOITER_TIME  # a task's wait for its duration (vehicles.builder)


class Adopt(Protocol):
    """The controller's port to switch plans (`Controller.adopt`), as its parts call it; `failure`: what the
    new plan repairs, remembered with it (for the journal and a resume)."""

    def __call__(
        self,
        schedule: Schedule,
        mission: Mission,
        declared: Sequence[str] | None,
        now: float,
        *,
        why: str,
        event: int | None,
        failure: Failure | None = None,
    ) -> list[Action]: ...


@dataclass(frozen=True, kw_only=True)
class Adjustment:
    """What adopting a new plan version asks of the fleet, and the execution state it leaves."""

    plan: ActivePlan  # the new version
    actions: tuple[Action, ...]  # uploads (and holds before whole uploads), then releases, then resumes
    current: Mapping[str, int]  # the item each dispatched or released vehicle is made to go to
    commanded: Mapping[str, tuple[int, int]]  # vehicle -> (seq made current, seq before), until seen
    fired: Mapping[str, float]  # the transitions of the new plan already passed, and when
    uploaded: tuple[str, ...]  # vehicles whose items changed
    resumed: tuple[str, ...]  # halted vehicles sent back to AUTO
    held: tuple[str, ...]  # vehicles put in their reaction while their whole mission is replaced
    outside: tuple[str, ...]  # uploaded though the repair did not declare them changed


def adopt(
    old: ActivePlan,
    new: ActivePlan,
    progress: Progress,
    *,
    visited: Mapping[str, Sequence[tuple[int, int]]],
    halted: Collection[str],
    paused: Collection[str],
    aborted: Collection[str],
    declared: Collection[str] | None,
    reaction: Callable[[str], str],
    now: float,
) -> Adjustment:
    """Dispatch and upload only the vehicles whose items changed; `declared` are the vehicles the
    repair says it changed (None: not known, e.g. a predicted branch). Over 80 lines: one pass over the
    vehicles, each case (resumed, uploaded, released, kept) beside the others it must not contradict."""
    p = progress
    current = dict(p.current)
    commanded: dict[str, tuple[int, int]] = {}
    loads: list[Action] = []
    releases: list[SetCurrent] = []
    uploads, outside, held = [], [], []
    fired_for: dict[str, tuple[str, ...]] = {}
    for v in new.net.colours:
        if v in p.lost or v in aborted:
            fired_for[v] = new.transitions_of(v)
            continue
        seq = current.get(v, 0)
        if new.digests[v] == old.digests.get(v):
            fired_for[v] = new.passed(v, seq)
            continue
        if declared is not None and v not in declared:
            outside.append(v)
        inside = carry_on(old, new, v, p, now)
        if inside is not None:
            # inside a task that carries on: the vehicle resumes at the item it is on, the wait shortened to
            # what is left of it, instead of going back to the hold before the task and doing it again
            resume, items = inside
            new = with_items(new, v, items)
            fired = new.passed(v, resume)
        else:
            resume, fired = resume_point(old, new, v, p, visited)
            items = new.items[v]
        fired_for[v] = fired
        same_length = len(items) == len(old.items.get(v, ()))
        rng = first_difference(old.items[v], items) if same_length else None
        if rng is not None:
            part = tuple(items[rng[0] : rng[1] + 1])
            loads.append(Upload(vehicle=v, items=part, partial=True, version=new.version, digest=new.digests[v]))
        else:
            if v not in halted and v not in paused:
                # a whole new mission for a vehicle flying its old one: ArduPilot runs each item as it
                # arrives, so the vehicle holds while its mission is replaced, then goes on (AUTO below)
                why = f"hold while version {new.version} is uploaded"
                loads.append(SetMode(vehicle=v, mode=reaction(v), why=why))
                held.append(v)
            loads.append(Upload(vehicle=v, items=items, partial=False, version=new.version, digest=new.digests[v]))
        uploads.append(v)
        commanded[v] = (resume, current.get(v, 0))
        current[v] = resume
        releases.append(SetCurrent(vehicle=v, seq=resume, why=f"dispatch to version {new.version}"))
    # a transition is fired in the new plan once any of its vehicles is past it
    fired_new: dict[str, float] = {}
    for ts in fired_for.values():
        for t in ts:
            fired_new.setdefault(t, min(now, new.net.transition(t).time))
    for t in fired_new:
        for v in new.net.transition(t).agents:
            hold = new.holds.get(v, {}).get(t)
            if (
                v in fired_for
                and t not in fired_for[v]
                and v not in p.lost
                and v not in uploads
                and hold is not None
                and current.get(v) == hold
            ):
                commanded[v] = (hold + 1, current[v])
                current[v] = hold + 1
                releases.append(SetCurrent(vehicle=v, seq=hold + 1, why=f"{t} passed by its partners"))
    resumed = [v for v in sorted({*halted, *held}) if v not in p.lost]
    resumes = [SetMode(vehicle=v, mode="AUTO", why=f"resume on version {new.version}") for v in resumed]
    return Adjustment(
        plan=new,
        actions=(*loads, *releases, *resumes),
        current=current,
        commanded=commanded,
        fired=fired_new,
        uploaded=tuple(uploads),
        resumed=tuple(resumed),
        held=tuple(held),
        outside=tuple(outside),
    )


def resume_point(
    old: ActivePlan, new: ActivePlan, v: str, progress: Progress, visited: Mapping[str, Sequence[tuple[int, int]]]
) -> tuple[int, tuple[str, ...]]:
    """Where a vehicle whose items changed starts in the new plan, and the transitions behind it.

    Its next unfinished step is the first place holding an unfinished task (or its end); it is
    dispatched along the transit before it, from the last way point of that transit it has already
    reached (a rover goes back to the junction rather than across country).
    """
    net, done = new.net, progress.done
    steps: list[tuple[str, list[str]]] = [("", [])]  # the places before the first transition (its name unread)
    for n in new.routes[v]:
        if ids.is_transition(n):
            steps.append((n, []))
        else:
            steps[-1][1].append(n)
    k = next(
        (
            i
            for i, (_, ps) in enumerate(steps)
            if i > 0
            and any(
                (net.place(q).kind == "task" and net.place(q).task not in done) or net.place(q).kind == "end"
                for q in ps
            )
        ),
        len(steps) - 1,
    )
    holds = new.holds[v]
    ts = [t for t, _ in steps[1:]]
    prev_t, prev_places = steps[k - 1]
    transit = [q for q in prev_places if net.place(q).kind == "transit" and len(net.place(q).path) > 1]
    started = bool(visited.get(v)) or progress.current.get(v, 0) > min(old.holds.get(v, {}).values(), default=0)
    if k - 1 >= 1 and transit:
        first = holds[prev_t] + 1
        end = holds.get(steps[k][0], len(new.items[v]) - 1)
        way = [i for i in range(first, end) if new.items[v][i].ref == transit[0]]
        seen = set(visited.get(v, ()))
        reached = [i for i in way if new.items[v][i].wire_xy() in seen]
        return (reached[-1] if reached else first), tuple(ts[: k - 1])
    if k - 1 >= 1 or (k == 1 and started):
        t = steps[k][0]
        return holds[t], tuple(ts[: k - 1])
    return holds[steps[1][0]], ()


def carry_on(
    old: ActivePlan, new: ActivePlan, v: str, progress: Progress, now: float
) -> tuple[int, tuple[MissionItem, ...]] | None:
    """Where a vehicle inside a running task resumes in the new plan, and its new items; None when it is not
    inside one, or the new plan does not keep that task for it in the same items.

    The item it is on keeps its offset from the task's first item; a wait it is in keeps only what is left
    of the task's time since the task began (the firmware restarts an item made current or rewritten).
    """
    seq = progress.current.get(v, 0)
    items = old.items.get(v, ())
    ref = items[seq].ref if 0 < seq < len(items) else None
    if ref is None or not ids.is_place(ref) or ref not in old.net.places:
        return None
    place = old.net.place(ref)
    task = place.task
    if place.kind != "task" or task is None or task not in progress.running or task in progress.done:
        return None
    if not carried_on(old, new, task, v):
        return None  # the repair does the task again (another recipe, time or crew): from its hold
    first_old = next(i for i, it in enumerate(items) if it.ref == ref)
    first_new = next((i for i, it in enumerate(new.items[v]) if it.ref == ref), None)
    if first_new is None:
        return None
    at = first_new + seq - first_old
    mine = list(new.items[v])
    if at >= len(mine) or mine[at].ref != ref or mine[at].command != items[seq].command:
        return None
    wait = mine[at].param1
    if mine[at].command == WAIT and wait is not None:
        left = max(0.0, wait - (now - progress.running[task]))
        mine[at] = replace(mine[at], param1=round(left, 1))
    return at, tuple(mine)


def carried_on(old: ActivePlan, new: ActivePlan, task: str, v: str) -> bool:
    """Whether the new plan keeps the task as it runs: same recipe and start, `v` still in its crew."""
    try:
        before, after = old.fleet.schedule.task(task), new.fleet.schedule.task(task)
    except KeyError:
        return False
    return (
        before.recipe == after.recipe
        and abs(before.start - after.start) <= EPS
        and v in before.agents
        and v in after.agents
    )


def with_items(plan: ActivePlan, v: str, items: tuple[MissionItem, ...]) -> ActivePlan:
    """The plan with vehicle `v`'s items replaced (and its digest with them)."""
    if items == plan.items[v]:
        return plan
    fleet = replace(plan.fleet, items={**plan.items, v: items})
    return replace(plan, fleet=fleet, digests={**plan.digests, v: digest(items)})


def reaction(mission: Mission, v: str) -> str:
    """The mode a vehicle holds in while its plan is repaired: the mission's for its kind, else a stop."""
    kind = mission.vehicles[v].kind
    return mission.reactions.get(kind) or DEFAULT_REACTION[kind]


def stale_contingency(result: RepairResult, schedule: Schedule, done: Collection[str], now: float) -> str:
    """Why a contingency prepared at planning time no longer fits the execution (empty when it does)."""
    for st in result.schedule.tasks:
        if st.task in done:
            try:
                old = schedule.task(st.task)
            except KeyError:
                return f"{st.task} was done but is not in the current plan"
            if old.recipe != st.recipe:
                return f"{st.task} was done with {old.recipe}"
        elif st.task in result.changed_tasks and st.start < now - EPS:
            return f"{st.task} would have started at {st.start:g} s, it is {now:.0f} s"
    return ""


def plan_record(plan: ActivePlan, now: float, why: str) -> PlanRecord:
    """The journal's record of a plan version: its schedule, what it dropped, each vehicle's digest."""
    s = plan.fleet.schedule
    return PlanRecord(
        time=now,
        version=plan.version,
        why=why,
        objective=s.objective,
        makespan=s.makespan,
        tasks={
            t.task: {"recipe": t.recipe, "start": t.start, "end": t.end, "agents": sorted(t.agents)} for t in s.tasks
        },
        dropped=list(s.dropped),
        digests=dict(plan.digests),
    )
