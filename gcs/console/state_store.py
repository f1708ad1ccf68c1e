"""The console's one ConsoleState, owned here and handed to whoever shows it (the app, or a script)."""

from __future__ import annotations

from collections.abc import Callable

from gcs.console.model import ConsoleState, Publish, Severity


def _nobody(_state: ConsoleState) -> None:
    return None


class StateStore:
    """Holds the latest ConsoleState; every change goes through `set`, which hands it to the sink.

    Everything runs on one event loop, so a change is a plain function of the state before it."""

    def __init__(self, state: ConsoleState) -> None:
        self._state = state
        self._sink: Publish = _nobody

    @property
    def state(self) -> ConsoleState:
        return self._state

    def attach(self, sink: Publish) -> None:
        self._sink = sink

    def detach(self) -> None:
        self._sink = _nobody

    def set(self, state: ConsoleState) -> None:
        self._state = state
        self._sink(state)

    def update(self, change: Callable[[ConsoleState], ConsoleState]) -> None:
        self.set(change(self._state))

    def log(self, kind: str, text: str, severity: Severity = "info") -> None:
        self.set(self._state.log(kind, text, severity))
