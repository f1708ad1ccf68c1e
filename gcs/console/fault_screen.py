"""Pick a fault to inject into the simulated fleet (the demo's stub vehicles)."""

from __future__ import annotations

from typing import ClassVar

from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical
from textual.screen import ModalScreen
from textual.widgets import OptionList, Static


class FaultScreen(ModalScreen[str | None]):
    """Returns the chosen fault's name, or None when dismissed."""

    DEFAULT_CSS = """
    FaultScreen { align: center middle; }
    FaultScreen > Vertical { width: 60; max-width: 100%; height: auto; max-height: 100%;
                             border: round $warning; background: $surface; padding: 0 1; }
    FaultScreen OptionList { height: auto; max-height: 12; }
    """
    BINDINGS: ClassVar = [Binding("escape", "cancel", "cancel", show=False)]

    def __init__(self, faults: tuple[str, ...]) -> None:
        super().__init__()
        self.faults = faults

    def compose(self) -> ComposeResult:
        with Vertical():
            yield Static("Inject a fault (enter to inject, escape to cancel)")
            yield OptionList(*self.faults, id="faults")

    def on_option_list_option_selected(self, event: OptionList.OptionSelected) -> None:
        self.dismiss(self.faults[event.option_index])

    def action_cancel(self) -> None:
        self.dismiss(None)
