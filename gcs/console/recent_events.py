"""The last few events under the tabs, on terminals tall enough to spare the rows."""

from __future__ import annotations

from rich.text import Text
from textual.reactive import reactive
from textual.widget import Widget

from gcs.console.event_log import event_line
from gcs.console.model import EventRow


def one_line(e: EventRow) -> EventRow:
    """The event with a multi-line text folded onto one line (` ⏎ ` between its lines)."""
    return (
        e
        if "\n" not in e.text
        else EventRow(
            time=e.time,
            kind=e.kind,
            severity=e.severity,
            text=" ⏎ ".join(x.strip() for x in e.text.splitlines() if x.strip()),
        )
    )


class RecentEvents(Widget):
    """The newest `rows` events, oldest first, one line each; the full log is the Events tab. When the layout
    gives it fewer lines, the oldest make way: the newest line is always the bottom one."""

    DEFAULT_CSS = "RecentEvents { height: auto; }"

    # layout: the widget grows with the first events instead of keeping the height of the first render
    events: reactive[tuple[EventRow, ...]] = reactive((), layout=True)
    rows: reactive[int] = reactive(6, layout=True)

    def get_content_height(self, container, viewport, width: int) -> int:
        return max(1, min(self.rows, len(self.events)))

    def render(self) -> Text:
        room = min(self.rows, self.size.height) if self.size.height else self.rows
        out = Text(no_wrap=True, overflow="ellipsis")
        for i, e in enumerate(self.events[-room:] if room > 0 else ()):
            if i:
                out.append("\n")
            out.append_text(event_line(one_line(e)))
        return out
