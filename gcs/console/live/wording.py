"""The console's words for the runner's records (the event log) and for a proposed repair."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from gcs.console.model import Severity
from missions.net import ids
from missions.repair import RepairResult
from missions.schedule import Schedule


def _num(x: Any) -> str:
    return f"{x:g}" if isinstance(x, int | float) else "?"


def _names(xs: Any) -> str:
    return ", ".join(map(str, xs)) if xs else "none"


def record_line(r: Mapping[str, Any]) -> tuple[str, str, Severity] | None:
    """A runner record as (kind, text, severity) for the event log; None for records only the journal wants."""
    kind = r.get("type", "?")
    match kind:
        case "plan":
            head = (
                f"plan v{r.get('version')} ({r.get('why')}): objective {_num(r.get('objective'))}, "
                f"makespan {_num(r.get('makespan'))} s"
            )
            if r.get("dropped"):
                head += f", dropped {_names(r['dropped'])}"
            if "uploaded" in r:
                head += f"; new items for {_names(r['uploaded'])}, untouched {_names(r.get('untouched'))}"
            return "plan", head, "info"
        case "upload":
            what = (
                f"items {r.get('first')}–{r.get('first', 0) + r.get('items', 0) - 1} rewritten"
                if r.get("partial")
                else f"{r.get('items')} items uploaded"
            )
            if r.get("ok"):
                return "upload", f"{r.get('vehicle')}: {what} and verified ({r.get('seconds')} s)", "info"
            return "upload", f"{r.get('vehicle')}: upload failed: {r.get('error')}", "error"
        case "upload_skipped":
            return "upload", f"{r.get('vehicle')}: items already on board", "info"
        case "fence_upload":
            what = "geofence" if r.get("what") == "fence" else "rally points"
            if r.get("ok"):
                return "upload", f"{r.get('vehicle')}: {what} ({r.get('items')} items) uploaded and verified", "info"
            return "upload", f"{r.get('vehicle')}: {r.get('error') or what + ' upload failed'}", "error"
        case "started":
            return "start", f"{r.get('vehicle')} started (armed, AUTO)", "info"
        case "firing":
            parts = []
            if r.get("finished"):
                parts.append(f"done {_names(r['finished'])}")
            if r.get("started"):
                parts.append(f"start {_names(r['started'])}")
            return (
                "firing",
                f"{r.get('transition')} fired for {_names(r.get('vehicles'))}: " + ("; ".join(parts) or "synchronised"),
                "info",
            )
        case "event":
            return "event", _event_text(r), "info" if r.get("class") == "info" else "warning"
        case "diagnosis":
            f = r.get("failure", {})
            what = ", ".join(
                f"{k} {v if not isinstance(v, list) else '–'.join(v)}" for k, v in f.items() if k != "kind"
            )
            return (
                "diagnosis",
                (
                    f"event {r.get('id')}: {f.get('kind')} ({what}), {r.get('class')}; "
                    f"vehicles {_names(r.get('vehicles'))}, downstream {_names(r.get('downstream'))}"
                    + (f"; halted {_names(r['halted'])}" if r.get("halted") else "")
                ),
                "warning",
            )
        case "repair_request":
            return (
                "repair",
                f"event {r.get('id')}: repairing (running {_names(r.get('running'))}, done {_names(r.get('done'))})…",
                "info",
            )
        case "repair":
            level = r.get("level")
            where = (
                "from scratch"
                if r.get("scratch") or level == -1
                else "with the whole team"
                if level == 0
                else f"locally at {r.get('node')} (level {level})"
            )
            return (
                "repair",
                (
                    f"event {r.get('id')}: repaired {where} in {r.get('seconds')} s; tasks "
                    f"{_names(r.get('changed_tasks'))}, vehicles {_names(r.get('changed_vehicles'))}"
                    + (f", dropped {_names(r['dropped'])}" if r.get("dropped") else "")
                ),
                "info",
            )
        case "repair_resolved":
            return (
                "repair",
                f"event {r.get('id')}: approved {r.get('waited')} s after it was proposed: solved again "
                "from where the fleet is now",
                "info",
            )
        case "repair_failed":
            return "repair", f"event {r.get('id')}: repair failed ({r.get('error')})", "error"
        case "contingency":
            return "repair", f"event {r.get('id')}: prepared contingency {r.get('event')} adopted", "info"
        case "contingency_stale":
            return (
                "repair",
                f"event {r.get('id')}: contingency {r.get('event')} no longer fits ({r.get('why')})",
                "warning",
            )
        case "approval_needed" | "approved" | "rejected" | "repair_ignored" | "branches":
            # the backend words the proposal and the operator's answer itself
            return None
        case "contingencies":
            return "plan", f"contingencies prepared for {_names(r.get('events'))}", "info"
        case "replan_request":
            return "replan", f"re-planning the rest of the mission ({r.get('why')})…", "info"
        case "replan_failed":
            return "replan", f"replan failed: {r.get('error')}", "error"
        case "pause" | "resume":
            skipped = r.get("skipped") or {}
            tail = "; " + "; ".join(f"{v} skipped ({why})" for v, why in skipped.items()) if skipped else ""
            return "action", f"{kind} {_names(r.get('vehicles'))}{tail}", "info"
        case "safety":
            outs = r.get("vehicles") or []
            bad = [o for o in outs if not o.get("ok")]
            text = f"{r.get('command')} ({r.get('why')}): " + "; ".join(
                f"{o.get('vehicle')} {o.get('done')}" + (f" ({o['reason']})" if o.get("reason") else "") for o in outs
            )
            return "safety", text if outs else f"{r.get('command')}: no vehicle", "error" if bad else "info"
        case "operator":
            return None  # the safety record that follows says what was done
        case "not_started":
            return "start", f"{r.get('vehicle')} not started: {r.get('why')}", "error"
        case "abort":
            return "action", f"abort {_names(r.get('vehicles'))} ({r.get('mode') or 'RTL/HOLD'})", "warning"
        case "finished":
            status = r.get("status")
            return (
                "finished",
                f"mission {status}" + (f": {r['why']}" if r.get("why") else ""),
                "info" if status == "complete" else "error",
            )
        case "warning":
            extra = f" ({_names(r['vehicles'])})" if r.get("vehicles") else ""
            return "warning", f"{r.get('detail')}{extra}", "warning"
        case "action_failed":
            return "action", f"{r.get('vehicle')}: {r.get('action')} failed: {r.get('error')}", "error"
        case "time_limit":
            return "run", f"time limit of {r.get('seconds')} s reached: aborting", "error"
    fields = ", ".join(f"{k} {v}" for k, v in r.items() if k not in ("type", "time"))
    return kind, fields, "info"


def _event_text(r: Mapping[str, Any]) -> str:
    head = f"event {r['id']}: " if r.get("id") is not None else ""
    who = f"{r.get('vehicle')}: " if r.get("vehicle") else ""
    what = str(r.get("kind"))
    for key in ("service", "task"):
        if r.get(key):
            what += f" {r[key]}"
    if r.get("road"):
        what += " " + "–".join(r["road"])
    tail = f" — {r['detail']}" if r.get("detail") else ""
    cls = f" [{r['class']}]" if r.get("class") and r.get("class") != "info" else ""
    queued = " (queued behind the repair under way)" if r.get("queued") else ""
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
