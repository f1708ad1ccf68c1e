"""The console's words for the runner's records (the event log) and for a proposed repair."""

from __future__ import annotations

from typing import Any

from gcs.console.model import Severity
from gcs.execution.records import (
    Aborted,
    AdoptedPlan,
    ApprovalNeeded,
    Approved,
    Branches,
    Contingencies,
    ContingencyAdopted,
    ContingencyStale,
    Continued,
    Diagnosed,
    EventRecord,
    Failsafes,
    FenceUploaded,
    Fired,
    GuidedGoto,
    MissionChangedElsewhere,
    NotStarted,
    OperatorCommand,
    Paused,
    PlanRecord,
    Record,
    Rejected,
    Repaired,
    RepairFailed,
    RepairIgnored,
    RepairRequested,
    RepairResolved,
    ReplanFailed,
    ReplanRequested,
    RunFinished,
    SafetyDone,
    SendFailed,
    Started,
    TimeLimit,
    Uploaded,
    UploadSkipped,
    Warned,
)
from gcs.execution.records.survey import SurveyLaneFlown, SurveyReported
from missions.net import ids
from missions.repair import RepairResult
from missions.schedule import Schedule


def _num(x: Any) -> str:
    return f"{x:g}" if isinstance(x, int | float) else "?"


def _names(xs: Any) -> str:
    return ", ".join(map(str, xs)) if xs else "none"


def record_line(r: Record) -> tuple[str, str, Severity] | None:
    """A runner record as (kind, text, severity) for the event log; None for records only the journal wants.
    Over 80 lines: one case per record class in one match, so that a new class shows where its words go."""
    match r:
        case AdoptedPlan() | PlanRecord():
            head = f"plan v{r.version} ({r.why}): objective {_num(r.objective)}, makespan {_num(r.makespan)} s"
            if r.dropped:
                head += f", dropped {_names(r.dropped)}"
            if isinstance(r, AdoptedPlan):
                head += f"; new items for {_names(r.uploaded)}, untouched {_names(r.untouched)}"
            return "plan", head, "info"
        case Uploaded():
            what = (
                f"items {r.first}–{(r.first or 0) + r.items - 1} rewritten"
                if r.partial
                else f"{r.items} items uploaded"
            )
            if r.ok:
                return "upload", f"{r.vehicle}: {what} and verified ({r.seconds} s)", "info"
            return "upload", f"{r.vehicle}: upload failed: {r.error}", "error"
        case UploadSkipped():
            return "upload", f"{r.vehicle}: items already on board", "info"
        case FenceUploaded():
            what = "geofence" if r.what == "fence" else "rally points"
            if r.ok:
                return "upload", f"{r.vehicle}: {what} ({r.items} items) uploaded and verified", "info"
            return "upload", f"{r.vehicle}: {r.error or what + ' upload failed'}", "error"
        case Started():
            return "start", f"{r.vehicle} started (armed, AUTO)", "info"
        case Fired():
            parts = []
            if r.finished:
                parts.append(f"done {_names(r.finished)}")
            if r.started:
                parts.append(f"start {_names(r.started)}")
            return (
                "firing",
                f"{r.transition} fired for {_names(r.vehicles)}: " + ("; ".join(parts) or "synchronised"),
                "info",
            )
        case EventRecord():
            return "event", _event_text(r), "info" if getattr(r, "event_class", None) == "info" else "warning"
        case Diagnosed():
            f = r.failure
            what = ", ".join(
                f"{k} {v if not isinstance(v, list) else '–'.join(v)}" for k, v in f.items() if k != "kind"
            )
            return (
                "diagnosis",
                (
                    f"event {r.id}: {f.get('kind')} ({what}), {r.event_class}; "
                    f"vehicles {_names(r.vehicles)}, downstream {_names(r.downstream)}"
                    + (f"; halted {_names(r.halted)}" if r.halted else "")
                ),
                "warning",
            )
        case RepairRequested():
            return "repair", f"event {r.id}: repairing (running {_names(r.running)}, done {_names(r.done)})…", "info"
        case Repaired():
            where = (
                "from scratch"
                if r.scratch or r.level == -1
                else "with the whole team"
                if r.level == 0
                else f"locally at {r.node} (level {r.level})"
            )
            return (
                "repair",
                (
                    f"event {r.id}: repaired {where} in {r.seconds} s; tasks "
                    f"{_names(r.changed_tasks)}, vehicles {_names(r.changed_vehicles)}"
                    + (f", dropped {_names(r.dropped)}" if r.dropped else "")
                ),
                "info",
            )
        case RepairResolved():
            return (
                "repair",
                f"event {r.id}: approved {r.waited} s after it was proposed: solved again from where the fleet is now",
                "info",
            )
        case RepairFailed():
            return "repair", f"event {r.id}: repair failed ({r.error})", "error"
        case ContingencyAdopted():
            return "repair", f"event {r.id}: prepared contingency {r.event} adopted", "info"
        case ContingencyStale():
            return "repair", f"event {r.id}: contingency {r.event} no longer fits ({r.why})", "warning"
        case ApprovalNeeded() | Approved() | Rejected() | RepairIgnored() | Branches():
            # the backend words the proposal and the operator's answer itself
            return None
        case Contingencies():
            return "plan", f"contingencies prepared for {_names(r.events)}", "info"
        case ReplanRequested():
            return (
                "replan",
                f"re-planning {_names(r.scope) if r.scope else 'the rest of the mission'} ({r.why})…",
                "info",
            )
        case ReplanFailed():
            return "replan", f"replan failed: {r.error}", "error"
        case Paused() | Continued():
            skipped = getattr(r, "skipped", None) or {}
            tail = "; " + "; ".join(f"{v} skipped ({why})" for v, why in skipped.items()) if skipped else ""
            return "action", f"{r.kind} {_names(r.vehicles)}{tail}", "info"
        case SafetyDone():
            outs = r.vehicles
            bad = [o for o in outs if not o.get("ok")]
            text = f"{r.command} ({r.why}): " + "; ".join(
                f"{o.get('vehicle')} {o.get('done')}" + (f" ({o['reason']})" if o.get("reason") else "") for o in outs
            )
            return "safety", text if outs else f"{r.command}: no vehicle", "error" if bad else "info"
        case OperatorCommand():
            return None  # the safety record that follows says what was done
        case GuidedGoto():
            said = "on its way" if r.ok else f"refused: {r.error}"
            where = f"{r.lat:.6f},{r.lon:.6f} at {r.alt:g} m"
            return (
                "action",
                f"go to {r.vehicle}: {where}: {said}; the plan holds it (r gives it back)",
                ("info" if r.ok else "error"),
            )
        case NotStarted():
            return "start", f"{r.vehicle} not started: {r.why}", "error"
        case Aborted():
            return "action", f"abort {_names(r.vehicles)} ({r.mode or 'RTL/HOLD'})", "warning"
        case RunFinished():
            return (
                "finished",
                f"mission {r.status}" + (f": {r.why}" if r.why else ""),
                "info" if r.status == "complete" else "error",
            )
        case Warned():
            extra = f" ({_names(r.vehicles)})" if r.vehicles else ""
            return "warning", f"{r.detail}{extra}", "warning"
        case SendFailed():
            return "action", f"{r.vehicle}: {r.action} failed: {r.error}", "error"
        case TimeLimit():
            return "run", f"time limit of {r.seconds} s reached: aborting", "error"
        case Failsafes():
            return "preflight", r.line, "warning" if r.warning else "info"
        case SurveyLaneFlown():
            return "survey", f"{r.task}: {r.vehicle} flew a lane ({r.photos} photos); {r.flown}/{r.lanes} lanes", "info"
        case SurveyReported():
            # counts, not the photos' coordinates (the journal keeps those; the map draws them)
            shots = ", ".join(f"{v} {len(p)}" for v, p in sorted(r.photos.items())) or "none"
            return (
                "survey",
                f"{r.task}: {r.flown}/{r.lanes} lanes flown, photos {shots}, covered {100 * r.covered:.1f} %",
                "info",
            )
        case MissionChangedElsewhere():
            return "mission", f"{r.vehicle}: mission changed by GCS {r.by} ({r.out}): {r.what}", "warning"
    fields = ", ".join(f"{k} {v}" for k, v in r.data.items())
    return r.kind, fields, "info"


def _event_text(r: EventRecord) -> str:
    d = r.data
    head = f"event {r.id}: " if r.id is not None else ""
    who = f"{d.get('vehicle')}: " if d.get("vehicle") else ""
    what = str(r.what)
    for key in ("service", "task"):
        if d.get(key):
            what += f" {d[key]}"
    if d.get("road"):
        what += " " + "–".join(d["road"])
    tail = f" — {d['detail']}" if d.get("detail") else ""
    cls = f" [{d['class']}]" if d.get("class") and d.get("class") != "info" else ""
    queued = " (queued behind the repair under way)" if d.get("queued") else ""
    return f"{head}{who}{what}{cls}{tail}{queued}"


def repair_summary(before: Schedule, result: RepairResult) -> str:
    """What a repair changes, in words: recipes and vehicles of the changed tasks, what it drops."""
    old = {t.task: t for t in before.tasks}
    new = {t.task: t for t in result.schedule.tasks}
    parts = []
    for name in result.changed_tasks:
        a, b = old.get(name), new.get(name)
        if b is None:
            parts.append(f"{name} dropped")
        elif a is None:
            parts.append(f"{name} added ({b.recipe} by {_names(sorted(b.agents))})")
        elif a.recipe != b.recipe or set(a.agents) != set(b.agents):
            change = []
            if a.recipe != b.recipe:
                change.append(f"{a.recipe} → {b.recipe}")
            if set(a.agents) != set(b.agents):
                change.append(f"{','.join(sorted(a.agents))} → {','.join(sorted(b.agents))}")
            parts.append(f"{name}: {', '.join(change)}")
        else:
            parts.append(f"{name} retimed {a.start:g}→{b.start:g} s")
    for name in result.dropped:
        if name not in result.changed_tasks:
            parts.append(f"{name} dropped")
    for v in result.changed_vehicles:  # a new way round (a blocked road) shows in the travel, not the tasks

        def points(s: Schedule, v: str = v) -> set[str]:
            return {p for leg in s.travel if leg.agent == v for p in leg.path if not ids.is_here(p)}

        via = sorted(points(result.schedule) - points(before))
        if via:
            parts.append(f"{v} goes by {', '.join(via)}")
    where = (
        "from scratch"
        if result.level < 0
        else "whole team"
        if result.level == 0
        else f"local at {result.node}, level {result.level}"
    )
    return f"{'; '.join(parts) or 'no task changes'} ({where})"
