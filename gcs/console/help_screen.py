"""The help screen: every key of the console and what it does."""

from __future__ import annotations

from collections.abc import Iterable
from typing import ClassVar

from rich.text import Text
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import VerticalScroll
from textual.screen import ModalScreen
from textual.widgets import Static


def help_text(keys: Iterable[tuple[str, str]]) -> Text:
    t = Text("Elaia GCS console — keys\n\n", style="bold")
    for key, what in keys:
        t.append(f"  {key:<10}", style="bold")
        t.append(f"{what}\n")
    t.append("\n  ctrl+p    command palette (every action, by name)\n")
    t.append("  tab       move between panes; arrows move in a table or tree\n")
    t.append("\nPress escape, q or ? to close.", style="dim")
    return t


class HelpScreen(ModalScreen[None]):
    """Lists `keys` ((key, description) pairs, as the app binds them)."""

    DEFAULT_CSS = """
    HelpScreen { align: center middle; }
    HelpScreen > VerticalScroll { width: 72; max-width: 100%; height: auto; max-height: 100%;
                                  border: round $accent; background: $surface; padding: 0 1; }
    """
    BINDINGS: ClassVar = [Binding("escape,q,question_mark", "dismiss", "close", show=False)]

    def __init__(self, keys: Iterable[tuple[str, str]]) -> None:
        super().__init__()
        self.keys = tuple(keys)

    def compose(self) -> ComposeResult:
        with VerticalScroll():
            yield Static(help_text(self.keys), id="help-text")

    async def action_dismiss(self, result: None = None) -> None:
        self.dismiss(result)
