"""Pick a fault to inject into the simulated fleet (the demo's stub vehicles)."""

from __future__ import annotations

from typing import ClassVar

from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical
from textual.screen import ModalScreen
from textual.widgets import OptionList, Static
from textual.widgets.option_list import Option

INJECTED = "  (injected)"


class FaultScreen(ModalScreen[str | None]):
    """Returns the chosen fault's name, or None when dismissed; the faults injected already are marked and
    cannot be chosen again."""

    DEFAULT_CSS = """
    FaultScreen { align: center middle; }
    FaultScreen > Vertical { width: 60; max-width: 100%; height: auto; max-height: 100%;
                             border: round $warning; background: $surface; padding: 0 1; }
    FaultScreen OptionList { height: auto; max-height: 12; }
    """
    BINDINGS: ClassVar = [Binding("escape", "cancel", "cancel", show=False)]

    def __init__(self, faults: tuple[str, ...], injected: tuple[str, ...] = ()) -> None:
        super().__init__()
        self.faults = faults
        self.injected = frozenset(injected)

    def compose(self) -> ComposeResult:
        with Vertical():
            yield Static("Inject a fault (enter to inject, escape to cancel)")
            yield OptionList(
                *(
                    Option(f"✓ {f}{INJECTED}" if f in self.injected else f"  {f}", disabled=f in self.injected)
                    for f in self.faults
                ),
                id="faults",
            )

    def on_option_list_option_selected(self, event: OptionList.OptionSelected) -> None:
        self.dismiss(self.faults[event.option_index])

    def action_cancel(self) -> None:
        self.dismiss(None)
