"""What the console asks before it acts on the whole fleet: what will happen, and to whom (no Textual here).

question = start_question(state)     # "Start the mission? ..." with the vehicles it arms, by name
"""

from __future__ import annotations

from dataclasses import dataclass

from gcs.console.model import ConsoleState
from gcs.safety import AIRBORNE_M, SafetyCommand, hold_mode


@dataclass(frozen=True, kw_only=True)
class Question:
    """A question to the operator and the answer that goes ahead (the key pressed again, or enter on it)."""

    text: str
    go: str  # the label of the answer that goes ahead


def _names(names: list[str]) -> str:
    return ", ".join(names) if names else "none"


def _by_kind(state: ConsoleState, names: list[str]) -> dict[str, list[str]]:
    kinds: dict[str, list[str]] = {}
    for n in names:
        kinds.setdefault(str(state.mission.vehicles[n].kind), []).append(n)
    return kinds


def _fleet(state: ConsoleState) -> list[str]:
    return [v.name for v in state.vehicles] or sorted(state.mission.vehicles)


def start_question(state: ConsoleState) -> Question:
    """Before `s`: every vehicle of the plan is armed and goes AUTO (the plan uploaded first if need be)."""
    who = sorted(state.items) if state.items else _fleet(state)
    copters = _by_kind(state, who).get("copter", [])
    planned = "the plan" if state.schedule is not None else "the plan (none yet: plan first, p)"
    text = (
        f"Start the mission with {_names(who)}? {planned.capitalize()} is uploaded first if it is not on board, "
        f"then every one of them is armed and switched to AUTO"
        + (f": copters {_names(copters)} take off." if copters else ".")
    )
    return Question(text=text, go=f"start: arm {_names(who)}")


def fleet_question(state: ConsoleState, command: SafetyCommand) -> Question:
    """Before a fleet-wide H / T / L / D: what each vehicle will do."""
    who = _fleet(state)
    kinds = _by_kind(state, who)
    copters, rovers = kinds.get("copter", []), kinds.get("rover", [])
    parts: list[str] = []
    if command == "hold":
        for kind, names in sorted(kinds.items()):
            parts.append(f"{kind}s {_names(names)} switch to {hold_mode(kind, state.mission.reactions)}")
        what = "; ".join(parts) + " and stop where they are; a running mission stops counting on them."
        label = "Hold"
    elif command == "rtl":
        what = "each goes back to its home" + (f" (copters {_names(copters)} fly back and land)." if copters else ".")
        label = "RTL"
    elif command == "land":
        parts = [f"copters {_names(copters)} land where they are"] if copters else []
        parts += [f"rovers {_names(rovers)} hold, then disarm"] if rovers else []
        what = "; ".join(parts) + "; a running mission ends."
        label = "Land"
    else:
        flying = [r.name for r in state.vehicles if r.kind == "copter" and r.armed and _airborne(r.altitude)]
        what = "every armed vehicle disarms" + (
            f", except copters {_names(flying)}, which are flying and refuse." if flying else "."
        )
        label = "Disarm"
    # `what` starts with a word of ours (never a vehicle's name, which keeps its case)
    return Question(text=f"{label} every vehicle ({_names(who)})? {what[0].upper()}{what[1:]}", go=f"{label} all")


def _airborne(altitude: float | None) -> bool:
    return altitude is None or altitude > AIRBORNE_M
