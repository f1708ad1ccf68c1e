"""The operator's safety commands — hold, RTL, land, disarm — as pure decisions (no I/O here).

    view = VehicleView(name="a", kind="copter", heard=True, armed=True, mode="AUTO", altitude=31.0,
                       modes=frozenset({"BRAKE", "LOITER", "RTL", "LAND"}))
    decide("disarm", view, reactions={})   # refused: a flying copter is not disarmed unless forced

`gcs.safety_link` carries the decisions out over the links and reports, per vehicle, what was done or why
not; the runner (`gcs run`, the console) and the console use it in every state of a mission: before the
start, running, paused, after an abort or a failure, after the mission ended.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Literal

SafetyCommand = Literal["hold", "rtl", "land", "disarm"]
COMMANDS: tuple[SafetyCommand, ...] = ("hold", "rtl", "land", "disarm")
COMING_DOWN = frozenset({"RTL", "LAND", "SMART_RTL", "AUTO_RTL"})  # copter modes that end landed and disarmed
AIRBORNE_M = 1.0  # metres above home from which a copter counts as flying (as the runner's landing check)
# the hold mode when the mission file names no reaction for a kind, first one the firmware has
DEFAULT_HOLD: Mapping[str, tuple[str, ...]] = {"copter": ("BRAKE", "LOITER"), "rover": ("HOLD",)}


@dataclass(frozen=True, kw_only=True)
class VehicleView:
    """What a decision needs to know of one vehicle (from the link's registry)."""

    name: str
    kind: str  # copter | rover
    heard: bool  # a heartbeat has come from it
    armed: bool | None = None
    mode: str | None = None
    altitude: float | None = None  # metres above home (GLOBAL_POSITION_INT relative_alt), None: not known
    modes: frozenset[str] = frozenset()  # the mode names its firmware has for its kind (empty: unknown)

    @property
    def flying(self) -> bool:
        """A copter armed and above AIRBORNE_M (an armed copter whose height is unknown counts as flying)."""
        if self.kind != "copter" or not self.armed:
            return False
        return self.altitude is None or self.altitude > AIRBORNE_M


@dataclass(frozen=True, kw_only=True)
class Step:
    """One thing to send: a mode change or a disarm (forced: ArduPilot's 21196, even in flight)."""

    action: Literal["mode", "disarm"]
    mode: str | None = None
    force: bool = False

    def __str__(self) -> str:
        if self.action == "mode":
            return f"mode {self.mode}"
        return "disarm (forced)" if self.force else "disarm"


@dataclass(frozen=True, kw_only=True)
class Decision:
    """What to do for one vehicle: `steps` to send in order, or `skip` (why nothing is sent, and whether
    that is a refusal or merely nothing to do)."""

    vehicle: str
    command: SafetyCommand
    steps: tuple[Step, ...] = ()
    skip: str | None = None
    refused: bool = False  # the GCS refuses (a flying copter's disarm without force), not "nothing to do"
    note: str = ""  # how the command is carried out for this kind (a rover's land is HOLD then disarm)


@dataclass(frozen=True, kw_only=True)
class Outcome:
    """What was done for one vehicle, or why not; `reason` is the vehicle's own (COMMAND_ACK + STATUSTEXT)."""

    vehicle: str
    command: SafetyCommand
    ok: bool
    done: str  # what happened, in words: "mode BRAKE", "disarmed", "nothing to do: not armed"
    reason: str | None = None

    def to_json(self) -> dict:
        return {
            "vehicle": self.vehicle,
            "command": self.command,
            "ok": self.ok,
            "done": self.done,
            **({"reason": self.reason} if self.reason else {}),
        }

    @classmethod
    def from_json(cls, d: Mapping) -> Outcome:
        return cls(vehicle=d["vehicle"], command=d["command"], ok=d["ok"], done=d["done"], reason=d.get("reason"))

    def line(self) -> str:
        return f"{self.vehicle}: {self.command} {'ok' if self.ok else 'NOT DONE'}: {self.done}" + (
            f" ({self.reason})" if self.reason and self.reason not in self.done else ""
        )


@dataclass(frozen=True, kw_only=True)
class SafetyReport:
    """Every vehicle's outcome of one safety command."""

    command: str  # a SafetyCommand, or "leave" (what the GCS does to armed vehicles as it stops)
    why: str
    outcomes: tuple[Outcome, ...]

    @property
    def ok(self) -> bool:
        return all(o.ok for o in self.outcomes)

    def outcome(self, vehicle: str) -> Outcome | None:
        return next((o for o in self.outcomes if o.vehicle == vehicle), None)

    def to_json(self) -> dict:
        return {
            "command": self.command,
            "why": self.why,
            "ok": self.ok,
            "vehicles": [o.to_json() for o in self.outcomes],
        }

    def lines(self) -> list[str]:
        return [o.line() for o in self.outcomes]


def hold_mode(kind: str, reactions: Mapping[str, str], modes: Iterable[str] = ()) -> str:
    """The mission file's reaction for the kind, else BRAKE (LOITER where the firmware has no BRAKE) for a
    copter, HOLD for a rover.

    >>> hold_mode("copter", {}, {"LOITER", "RTL"})
    'LOITER'
    >>> hold_mode("rover", {"rover": "HOLD"})
    'HOLD'
    """
    if reactions.get(kind):
        return reactions[kind].upper()
    have = set(modes)
    choices = DEFAULT_HOLD.get(kind, ("HOLD",))
    return next((m for m in choices if not have or m in have), choices[0])


def decide(command: SafetyCommand, v: VehicleView, *, reactions: Mapping[str, str], force: bool = False) -> Decision:
    """What `command` means for vehicle `v` now.

    hold: the mission's reaction mode; rtl: RTL; land: LAND for a copter, HOLD then disarm for a rover
    (a rover has no landing: it stops and its motors are disarmed); disarm: refused for a flying copter
    unless `force`. A vehicle that is not armed has nothing to hold, return or land: nothing is sent.
    """
    if command not in COMMANDS:
        raise ValueError(f"unknown safety command {command!r} (one of {', '.join(COMMANDS)})")
    d = Decision(vehicle=v.name, command=command)

    def skip(why: str, refused: bool = False) -> Decision:
        return Decision(vehicle=v.name, command=command, skip=why, refused=refused)

    if not v.heard:
        return skip("no heartbeat from it: nothing can be sent", refused=True)
    if command == "disarm":
        if v.armed is False:
            return skip("nothing to do: not armed")
        if v.flying and not force:
            alt = f"{v.altitude:.1f} m" if v.altitude is not None else "height unknown"
            return skip(
                f"refused: flying ({alt} above home); land it first, or force the disarm (it would fall)", refused=True
            )
        return Decision(vehicle=v.name, command=command, steps=(Step(action="disarm", force=force),))
    if v.armed is False:
        return skip("nothing to do: not armed")
    if command == "hold":
        mode = hold_mode(v.kind, reactions, v.modes)
        return _mode(d, v, mode)
    if command == "rtl":
        return _mode(d, v, "RTL")
    # land
    if v.kind == "copter":
        return _mode(d, v, "LAND")
    mode = hold_mode(v.kind, reactions, v.modes)
    return Decision(
        vehicle=v.name,
        command=command,
        note=f"a rover has no landing: {mode}, then disarm",
        steps=(Step(action="mode", mode=mode), Step(action="disarm")),
    )


def _mode(d: Decision, v: VehicleView, mode: str) -> Decision:
    if v.modes and mode not in v.modes:
        return Decision(
            vehicle=d.vehicle, command=d.command, refused=True, skip=f"its firmware has no mode {mode} for a {v.kind}"
        )
    return Decision(vehicle=d.vehicle, command=d.command, steps=(Step(action="mode", mode=mode),))


def parse_command(line: str) -> tuple[SafetyCommand, str | None, bool] | None:
    """A typed command (`gcs run`'s stdin): `hold [NAME|all]`, `rtl …`, `land …`, `disarm … [force]`;
    `(command, who, force)` with who None for all; None when the line is not one.

    >>> parse_command("rtl a")
    ('rtl', 'a', False)
    >>> parse_command("disarm all force")
    ('disarm', None, True)
    >>> parse_command("RTL") is None
    False
    """
    words = line.strip().split()
    if not words or words[0].lower() not in COMMANDS or len(words) > 3:
        return None
    command = words[0].lower()
    rest = words[1:]
    force = bool(rest) and rest[-1].lower() in ("force", "--force", "!")
    if force:
        rest = rest[:-1]
    if len(rest) > 1:
        return None
    who = rest[0] if rest else None
    if who is not None and who.lower() == "all":
        who = None
    return command, who, force  # type: ignore[return-value]


def leaving_steps(v: VehicleView, reactions: Mapping[str, str]) -> Decision:
    """What a GCS that stops commanding (Ctrl-C, a failed start, an abort, a fatal error) does to an armed
    vehicle so that none is left armed without a mission running: a flying copter returns home (RTL, it
    lands and disarms by itself), a copter on the ground is disarmed, a rover holds and is disarmed. A vehicle
    whose arming is not known (`armed` None) is treated as armed."""
    if v.armed is False:
        return Decision(vehicle=v.name, command="disarm", skip="nothing to do: not armed")
    if v.flying:
        if v.mode in COMING_DOWN:  # the operator's land or RTL stands: it lands and disarms by itself
            return Decision(vehicle=v.name, command="rtl", skip=f"nothing to do: in {v.mode}, it lands and disarms")
        return decide("rtl", v, reactions=reactions)
    if v.kind == "copter":
        return decide("disarm", v, reactions=reactions)
    return decide("land", v, reactions=reactions)
