"""A question with a few answers, each on a key (quit with armed vehicles, a rejected repair's vehicles)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical
from textual.screen import ModalScreen
from textual.widgets import OptionList, Static
from textual.widgets.option_list import Option


@dataclass(frozen=True, kw_only=True)
class Choice:
    key: str  # the key that answers it (also the value returned)
    label: str


class ChoiceScreen(ModalScreen[str | None]):
    """Returns the key of the answer chosen (its key, or enter on it), or None on escape."""

    DEFAULT_CSS = """
    ChoiceScreen { align: center middle; }
    ChoiceScreen > Vertical { width: 76; max-width: 100%; height: auto; max-height: 100%;
                              border: round $warning; background: $surface; padding: 0 1; }
    ChoiceScreen OptionList { height: auto; max-height: 10; }
    """
    BINDINGS: ClassVar = [Binding("escape", "cancel", "cancel", show=False)]

    def __init__(self, question: str, choices: tuple[Choice, ...]) -> None:
        super().__init__()
        self.question = question
        self.choices = choices

    def compose(self) -> ComposeResult:
        with Vertical():
            yield Static(self.question, id="question")
            yield OptionList(*(Option(f"{c.key}  {c.label}") for c in self.choices), id="choices")
            yield Static("escape: cancel", classes="dim")

    def on_key(self, event) -> None:
        for c in self.choices:
            if event.key == c.key:
                event.stop()
                self.dismiss(c.key)
                return

    def on_option_list_option_selected(self, event: OptionList.OptionSelected) -> None:
        self.dismiss(self.choices[event.option_index].key)

    def action_cancel(self) -> None:
        self.dismiss(None)
