"""The vehicles' own messages (STATUSTEXT): every one, with its vehicle, its severity as a word and the time."""

from __future__ import annotations

from rich.text import Text
from textual.app import ComposeResult
from textual.containers import Vertical
from textual.reactive import reactive
from textual.widgets import RichLog, Static

from gcs.console.model import MESSAGES_KEPT, VehicleMessage

_STYLE = {"error": "bold red", "warning": "yellow", "info": ""}
_MARK = {"error": "✗", "warning": "!", "info": " "}
SEVERITY_WIDTH = 9  # EMERGENCY


def message_line(m: VehicleMessage) -> Text:
    """`✗ 12:03:04    98s a  CRITICAL  PreArm: Need Position Estimate` (mission time once it runs)."""
    style = _STYLE[m.level]
    when = "    —" if m.time is None else f"{m.time:4.0f}s"
    t = Text(f"{_MARK[m.level]} {m.clock:<8} {when} ", style=style)
    t.append(f"{m.vehicle:<3} ", style="bold")
    t.append(f"{m.severity:<{SEVERITY_WIDTH}} ", style=style or "dim")
    t.append(m.shown, style=style)
    return t


def summary(messages: tuple[VehicleMessage, ...]) -> str:
    if not messages:
        return "no vehicle messages yet (STATUSTEXT: pre-arm checks, mission progress, failsafes)"
    bad = sum(m.level != "info" for m in messages)
    worst = f", {bad} warnings or worse" if bad else ""
    return f"{len(messages)} vehicle messages{worst}; newest at the bottom"


class MessagesView(Vertical):
    """Shows `messages`, appending what is new; the newest stays in view."""

    DEFAULT_CSS = """
    MessagesView { height: 1fr; }
    MessagesView > #messages-title { height: 1; }
    MessagesView > RichLog { height: 1fr; }
    """

    messages: reactive[tuple[VehicleMessage, ...]] = reactive(())

    def __init__(self, **kw) -> None:
        super().__init__(**kw)
        self._last: VehicleMessage | None = None  # the newest message written

    def compose(self) -> ComposeResult:
        yield Static(summary(()), id="messages-title")
        yield RichLog(wrap=True, min_width=20, markup=False, max_lines=MESSAGES_KEPT, id="messages-log")

    def watch_messages(self, new: tuple[VehicleMessage, ...]) -> None:
        if not self.is_mounted:
            return
        log = self.query_one(RichLog)
        # the state keeps the last few hundred: find where the lines written so far end
        start = next((i + 1 for i in range(len(new) - 1, -1, -1) if new[i] is self._last), None)
        if start is None:
            log.clear()
            start = 0
        for m in new[start:]:
            log.write(message_line(m))
        self._last = new[-1] if new else None
        self.query_one("#messages-title", Static).update(summary(new))

    def on_mount(self) -> None:
        self.watch_messages(self.messages)
