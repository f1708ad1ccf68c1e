"""The last few events under the tabs, on terminals tall enough to spare the rows."""

from __future__ import annotations

from rich.text import Text
from textual.reactive import reactive
from textual.widget import Widget

from gcs.console.event_log import event_line
from gcs.console.model import EventRow


class RecentEvents(Widget):
    """The newest `rows` events, oldest first; the full log is the Events tab."""

    DEFAULT_CSS = "RecentEvents { height: auto; }"

    events: reactive[tuple[EventRow, ...]] = reactive(())
    rows: reactive[int] = reactive(6)

    def render(self) -> Text:
        out = Text(no_wrap=True, overflow="ellipsis")
        for i, e in enumerate(self.events[-self.rows:]):
            if i:
                out.append("\n")
            out.append_text(event_line(e))
        return out
