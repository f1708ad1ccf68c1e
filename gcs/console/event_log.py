"""The event log: events, diagnoses and actions as lines, and the repair proposals awaiting a decision."""

from __future__ import annotations

from rich.text import Text
from textual.app import ComposeResult
from textual.containers import Vertical, VerticalScroll
from textual.reactive import reactive
from textual.widgets import RichLog

from gcs.console.model import EventRow, RepairProposal
from gcs.console.proposal_card import ProposalCard

_MARK = {"info": (" ", ""), "warning": ("!", "yellow"), "error": ("✗", "bold red")}


def event_line(e: EventRow) -> Text:
    """`  t+  12 s  kind   text`, with ! for warnings and ✗ for errors (readable without colour)."""
    mark, style = _MARK.get(e.severity, ("?", ""))
    when = "   —  " if e.time is None else f"{e.time:5.0f}s"
    t = Text(f"{mark} {when} ", style=style)
    t.append(f"{e.kind:<9} ", style="bold")
    t.append(e.text, style=style)
    return t


class EventLog(Vertical):
    """Shows `events` (appending what is new) and a card per proposal in `proposals`."""

    DEFAULT_CSS = """
    EventLog { height: 1fr; }
    EventLog > RichLog { height: 1fr; }
    EventLog > #proposals { height: auto; max-height: 8; }
    """

    events: reactive[tuple[EventRow, ...]] = reactive(())
    proposals: reactive[tuple[RepairProposal, ...]] = reactive(())

    def compose(self) -> ComposeResult:
        yield RichLog(wrap=True, min_width=20, markup=False, id="events")
        yield VerticalScroll(id="proposals")

    def watch_events(self, old: tuple[EventRow, ...], new: tuple[EventRow, ...]) -> None:
        if not self.is_mounted:
            return
        log = self.query_one(RichLog)
        if len(new) < len(old) or new[: len(old)] != old or not old:
            log.clear()
            old = ()
        for e in new[len(old) :]:
            log.write(event_line(e))

    async def watch_proposals(self, new: tuple[RepairProposal, ...]) -> None:
        if not self.is_mounted:
            return
        box = self.query_one("#proposals", VerticalScroll)
        await box.remove_children()
        await box.mount_all([ProposalCard(p) for p in new])

    async def on_mount(self) -> None:
        self.watch_events((), self.events)
        await self.watch_proposals(self.proposals)
