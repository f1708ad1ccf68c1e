"""One repair proposal: what it changes (tasks, vehicles, objective), with Approve and Reject buttons."""

from __future__ import annotations

from textual.app import ComposeResult
from textual.containers import Horizontal
from textual.message import Message
from textual.widgets import Button, Static

from gcs.console.model import RepairProposal


def describe(p: RepairProposal) -> str:
    """The proposal in one or two lines."""
    parts = [f"repair {p.id}: {p.summary}"]
    if p.tasks_changed:
        parts.append("tasks " + ", ".join(p.tasks_changed))
    if p.vehicles_changed:
        parts.append("vehicles " + ", ".join(p.vehicles_changed))
    if p.objective_before is not None and p.objective_after is not None:
        parts.append(f"objective {p.objective_before:g} → {p.objective_after:g}")
    if p.status != "pending":
        parts.append(p.status.upper())
    return "; ".join(parts)


class ProposalCard(Horizontal):
    """Posts Decided(id, approve) when a button is pressed; decided proposals have no buttons."""

    DEFAULT_CSS = """
    ProposalCard { height: auto; }
    ProposalCard > Static { width: 1fr; }
    ProposalCard > Button { min-width: 10; width: auto; height: 1; border: none; margin: 0 0 0 1; }
    """

    class Decided(Message):
        def __init__(self, proposal: str, approve: bool) -> None:
            super().__init__()
            self.proposal = proposal
            self.approve = approve

    def __init__(self, proposal: RepairProposal, **kw) -> None:
        super().__init__(**kw)
        self.proposal = proposal

    def compose(self) -> ComposeResult:
        yield Static(describe(self.proposal), classes="proposal-text")
        if self.proposal.status == "pending":
            yield Button("Approve", id="approve", variant="success", compact=True)
            yield Button("Reject", id="reject", variant="error", compact=True)

    def on_button_pressed(self, event: Button.Pressed) -> None:
        event.stop()
        self.post_message(self.Decided(self.proposal.id, event.button.id == "approve"))
