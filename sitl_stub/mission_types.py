"""The values the mission protocol passes around: a firmware's rules (`MissionRules`), what one call
produced (`Step`), a list change for the vehicle (`ListChanged`), and an upload in progress."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_stub.item import Item


@dataclass(frozen=True, kw_only=True)
class MissionRules:
    """How a firmware's mission protocol numbers, stores and refuses items (the defaults: ArduPilot's).

    Inside, the mission always holds home at 0 (the executor's numbering); with `seq_offset` 1 the
    wire's item 0 is the first command, and home is never sent (PX4).
    """

    seq_offset: int = 0
    partial_writes: bool = True  # False: MISSION_WRITE_PARTIAL_LIST is ignored
    staged: bool = False  # True: a new mission replaces the old only once complete; a refusal keeps the old
    store: Callable[[Item], Item | int] | None = None  # a mission item as kept, or a MAV_MISSION_RESULT
    jump_checks: bool = True  # ArduPilot refuses a DO_JUMP to item 0 or past the end
    received_text: str | None = "Flight plan received"
    refused_text: str | None = None  # said when an item is refused
    clear_while_running: bool = False  # ArduPilot answers ERROR to a clear while its mission runs


@dataclass(frozen=True, kw_only=True)
class ListChanged:
    """A list changed: replaced by an upload, cleared, rewritten from `start` to `end`, or left
    part new, part old by an upload refused or cancelled half-way ("refused")."""

    mission_type: int
    how: str  # "uploaded" | "cleared" | "partial" | "refused"
    start: int = 0
    end: int = 0


@dataclass(kw_only=True)
class Step:
    """What one call produced: messages to send, texts to say, list changes to apply."""

    send: list[mavlink.MAVLink_message] = field(default_factory=list)
    texts: list[tuple[int, str]] = field(default_factory=list)  # (severity, text), said after `send`
    events: list[ListChanged] = field(default_factory=list)


@dataclass(kw_only=True)
class Upload:
    """An upload in progress: who sends it, which items are still expected, what is written aside."""

    peer: tuple[int, int]
    mission_type: int
    first: int
    count: int  # one past the last seq expected
    partial: bool
    expected: int
    staged: list[Item] = field(default_factory=list)  # a fence (or a PX4 mission) is kept only once complete
    last_request: float = 0.0
    last_heard: float = 0.0
