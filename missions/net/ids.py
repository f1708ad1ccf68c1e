"""Place and transition ids of the plan net: written by the constructors here, read back by `parse`.

Ids stay text on the wire (plan JSON, mission items' `ref`, PNML, reduced place names), in the format
these functions write and no other module knows::

    p:<task>  p:start:<v>  p:transit:<v>:<k>  p:end:<v>  p:lane:<v>:<lane>:<n>  p:wait:<v>:<n>   places
    t:<n>  t:<n>:in  t:<n>:out                                                                transitions

Places the reduction makes are `r:<n>`. A place of a branch's course carries `@<event>` at its end (the end places are shared by both courses).
Names are the mission's, which may hold ':' or '@' themselves; the constructors are exact whatever the
names, and `parse` reads a vehicle before the last ':' of its part and a branch after the first '@'.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

PLACE = "p:"
TRANSITION = "t:"
_BRANCH = "@"
_HERE = "@"  # a point of the moment (where a vehicle was when a repair began), not a node

Kind = Literal["task", "start", "transit", "end", "lane", "wait", "transition"]
_VEHICLE_KINDS = ("start", "transit", "end", "lane", "wait")


@dataclass(frozen=True, kw_only=True)
class NodeId:
    """A parsed place or transition id; `text` is the id as written."""

    text: str
    kind: Kind
    task: str | None = None  # a task place: its task
    vehicle: str | None = None  # start, transit, end, lane and wait places: their vehicle
    index: str | None = None  # a transit's leg, a wait's or a transition's number, a lane's "<lane>:<n>"
    branch: str | None = None  # the event whose course the place belongs to

    @property
    def is_place(self) -> bool:
        return self.kind != "transition"

    @property
    def is_transition(self) -> bool:
        return self.kind == "transition"

    @property
    def is_task(self) -> bool:
        """A place where a task is done, in the main course or a branch's."""
        return self.kind == "task"

    @property
    def name(self) -> str:
        """The id without its place or transition prefix (how the team plan and reduced names show it)."""
        return self.text[len(PLACE) :]


def _at(branch: str | None) -> str:
    return f"{_BRANCH}{branch}" if branch else ""


def place(task: str, branch: str | None = None) -> str:
    """The place where a task is done."""
    return f"{PLACE}{task}{_at(branch)}"


def start(vehicle: str) -> str:
    """A vehicle's first place (its token before any transition)."""
    return f"{PLACE}start:{vehicle}"


def transit(vehicle: str, k: int, branch: str | None = None) -> str:
    """The k-th place of a vehicle moving between tasks."""
    return f"{PLACE}transit:{vehicle}:{k}{_at(branch)}"


def end(vehicle: str) -> str:
    """A vehicle's last place, shared by every course of its plan."""
    return f"{PLACE}end:{vehicle}"


def lane(vehicle: str, lane_no: int, n: int, branch: str | None = None) -> str:
    """The n-th waiting place of lane `lane_no` (tasks a vehicle does at once over partly overlapping spans)."""
    return f"{PLACE}lane:{vehicle}:{lane_no}:{n}{_at(branch)}"


def wait(vehicle: str, n: int, branch: str | None = None) -> str:
    """A vehicle's n-th moment of waiting between transitions that zero-length activities fused."""
    return f"{PLACE}wait:{vehicle}:{n}{_at(branch)}"


def transition(*parts: str | int) -> str:
    """A transition: `transition(3)` is the third synchronisation, `transition(7, "in")` a reduction's entry."""
    return TRANSITION + ":".join(str(p) for p in parts)


def reduced(n: int) -> str:
    """The n-th place the reduction of a net made (a node of the team plan)."""
    return f"r:{n}"


def branched(node: str, event: str) -> str:
    """The copy of a place in the course of `event`; end places are shared, so they stay as they are."""
    return node if parse(node).kind == "end" else f"{node}{_BRANCH}{event}"


def is_place(text: str) -> bool:
    return text.startswith(PLACE)


def is_transition(text: str) -> bool:
    return text.startswith(TRANSITION)


def is_transit(text: str) -> bool:
    """A place of a vehicle moving between tasks (its way points become waypoint items)."""
    return parse(text).kind == "transit" if is_place(text) else False


def parse(text: str) -> NodeId:
    """The parts of an id; raises ValueError for text that is no place or transition id."""
    if text.startswith(TRANSITION):
        return NodeId(text=text, kind="transition", index=text[len(TRANSITION) :])
    if not text.startswith(PLACE):
        raise ValueError(f"not a place or transition id: {text!r}")
    body = text[len(PLACE) :]
    head, sep, rest = body.partition(":")
    if sep and rest and head in _VEHICLE_KINDS:
        if head == "end":
            return NodeId(text=text, kind="end", vehicle=rest)
        base, _, branch = rest.partition(_BRANCH)
        if head == "start":
            return NodeId(text=text, kind="start", vehicle=base, branch=branch or None)
        if head == "lane":
            lane_part, _, n = base.rpartition(":")
            vehicle, _, lane_no = lane_part.rpartition(":")
            return NodeId(text=text, kind="lane", vehicle=vehicle, index=f"{lane_no}:{n}", branch=branch or None)
        vehicle, _, k = base.rpartition(":")
        return NodeId(text=text, kind=head, vehicle=vehicle, index=k, branch=branch or None)  # type: ignore[arg-type]
    task, _, branch = body.partition(_BRANCH)
    return NodeId(text=text, kind="task", task=task, branch=branch or None)


def label(text: str) -> str:
    """A place id without its prefix, any other text (a reduced place's name) as it is."""
    return text.removeprefix(PLACE)


def order_key(node: str) -> tuple[tuple[int, int, str], ...]:
    """Sort key so that t:2 comes before t:10 (numbers by value, the rest as text)."""
    return tuple((0, int(part), "") if part.isdigit() else (1, 0, part) for part in node.split(":"))


def here(vehicle: str, now: float) -> str:
    """The point of the moment where a vehicle was when a repair began (a travel point, not a node)."""
    return f"{_HERE}{vehicle}:{round(now)}"


def is_here(point: str) -> bool:
    """Whether a travel point is a point of the moment (see `here`)."""
    return point.startswith(_HERE)
