"""One status line: mission time, what the backend is busy with, pending repairs, auto-repair."""

from __future__ import annotations

from rich.text import Text
from textual.app import ComposeResult
from textual.containers import Horizontal
from textual.reactive import reactive
from textual.widgets import ProgressBar, Static

from gcs.console.model import ConsoleState


def status_text(state: ConsoleState) -> Text:
    t = Text(no_wrap=True, overflow="ellipsis")
    t.append(f"{state.mission.name} ", style="bold")
    t.append("t=—" if state.now is None else f"t={state.now:.0f}s")
    s = state.schedule
    t.append(f"  plan {s.status} {s.makespan:g}s" if s is not None else "  no plan")
    t.append(f"  repairs: {'AUTO' if state.auto_repair else 'ask'}")
    pending = len(state.pending())
    if pending:
        t.append(f"  {pending} repair{'s' if pending > 1 else ''} pending (a/x)", style="bold yellow")
    if state.activity:
        t.append(f"  {state.activity}", style="italic")
    return t


class StatusBar(Horizontal):
    """The status line; an indeterminate bar runs while `state.activity` is set."""

    DEFAULT_CSS = """
    StatusBar { height: 1; }
    StatusBar > Static { width: 1fr; }
    StatusBar > ProgressBar { width: 14; display: none; }
    StatusBar.-busy > ProgressBar { display: block; }
    """

    state: reactive[ConsoleState | None] = reactive(None)
    _text: Text | None = None

    def compose(self) -> ComposeResult:
        yield Static("", id="status-text")
        yield ProgressBar(total=None, show_percentage=False, show_eta=False, id="activity")

    def watch_state(self, state: ConsoleState | None) -> None:
        if not self.is_mounted or state is None:
            return
        text = status_text(state)
        if text != self._text:
            self._text = text
            # one line of a fixed width (1fr of a height-1 bar): no layout of the screen again, on the one loop
            self.query_one("#status-text", Static).update(text, layout=False)
        self.set_class(bool(state.activity), "-busy")

    def on_mount(self) -> None:
        self.watch_state(self.state)
