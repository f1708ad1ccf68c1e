"""What the console's key handlers may use of the app: narrow ports, not the app itself."""

from __future__ import annotations

from collections.abc import Awaitable, Callable, Coroutine
from dataclasses import dataclass
from typing import Any

from textual.screen import Screen

from gcs.console.choice_screen import Choice, ChoiceScreen
from gcs.console.confirmations import Question
from gcs.console.model import ConsoleBackend, ConsoleState

Handlers = dict[str, Callable[[], Any]]  # action name (ACTIONS) -> what its key does


@dataclass(frozen=True, kw_only=True)
class Ports:
    """The backend, the app's state and selection, and the app's ways to act, to say, to ask and to quit."""

    backend: ConsoleBackend
    act: Callable[..., None]  # act(label, call, *args): call in a worker, once at a time per label; errors logged
    note: Callable[..., None]  # note(kind, text, severity="info"): a line of the app's own in the log
    ask: Callable[[Screen[Any], Callable[[Any], None]], Any]  # a modal screen and what its answer does
    state: Callable[[], ConsoleState | None]
    selected: Callable[[], str | None]
    work: Callable[[Coroutine[Any, Any, Any], str], Any]  # a coroutine of the app's own in a worker
    exit: Callable[[], None]

    def confirm(self, question: Question, key: str, then: Callable[[], None]) -> None:
        """Ask `question`; `key` (or enter on it) goes ahead, anything else does nothing. Cancel comes first,
        so that enter on the highlighted answer does not act."""

        def chosen(answer: str | None) -> None:
            if answer == key:
                then()

        self.ask(
            ChoiceScreen(question.text, (Choice(key="c", label="cancel"), Choice(key=key, label=question.go))), chosen
        )


def act_on(ports: Ports, label: str, call: Callable[..., Awaitable[None]], *args: Any) -> Callable[[], None]:
    """A handler that runs `call(*args)` through the app."""
    return lambda: ports.act(label, call, *args)
