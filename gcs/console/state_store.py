"""The console's one ConsoleState, owned here and handed to whoever shows it (the app, or a script)."""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable

from gcs.console.model import ConsoleState, Publish, Severity


def _nobody(_state: ConsoleState) -> None:
    return None


class StateStore:
    """Holds the latest ConsoleState; every change goes through `set`, which hands it to the sink.

    Everything runs on one event loop, so a change is a plain function of the state before it. With
    `every` > 0 the sink gets at most one state per `every` seconds, the latest (a live fleet changes the
    state on every record and telemetry read; each state shown costs the screen a redraw on that loop)."""

    def __init__(self, state: ConsoleState, *, every: float = 0.0) -> None:
        self._state = state
        self._sink: Publish = _nobody
        self.every = every
        self._shown_at = -float("inf")
        self._later: asyncio.TimerHandle | None = None

    @property
    def state(self) -> ConsoleState:
        return self._state

    def attach(self, sink: Publish) -> None:
        self._sink = sink

    def detach(self) -> None:
        """The sink gets the state as it is now, then nothing more."""
        self._show()
        self._sink = _nobody

    def set(self, state: ConsoleState) -> None:
        self._state = state
        if self._later is not None:
            return  # shown when the handle fires, as it is then
        wait = self._shown_at + self.every - time.monotonic()
        if wait <= 0:
            self._show()
        else:
            self._later = asyncio.get_running_loop().call_later(wait, self._show)

    def _show(self) -> None:
        if self._later is not None:
            self._later.cancel()
            self._later = None
        self._shown_at = time.monotonic()
        self._sink(self._state)

    def update(self, change: Callable[[ConsoleState], ConsoleState]) -> None:
        self.set(change(self._state))

    def log(self, kind: str, text: str, severity: Severity = "info") -> None:
        self.set(self._state.log(kind, text, severity))
