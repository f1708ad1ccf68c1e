"""Between the console's threads: the faults a simulated fleet offers, and the mailbox that hands the
latest ConsoleState to the publisher thread."""

from __future__ import annotations

import threading
from typing import Any, Protocol

from gcs.console.model import ConsoleState


class FaultSource(Protocol):
    """Faults a simulated fleet can suffer (`gcs demo`); `inject` may block, it runs in a thread."""

    def names(self) -> tuple[str, ...]: ...

    def injected(self) -> tuple[str, ...]:
        """The names of the faults injected already (each is injected once)."""
        ...

    def inject(self, name: str, state: ConsoleState) -> str:
        """Apply the fault now; returns what was done, for the log."""
        ...

    def on_record(self, record: dict[str, Any], state: ConsoleState) -> str | None:
        """Every runner record (on the runner's thread): a line for the log when it does something."""
        ...


class Mailbox:
    """The latest state for the publisher thread; a newer one replaces one not yet taken."""

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._item: ConsoleState | None = None
        self._closed = False

    def put(self, item: ConsoleState) -> None:
        with self._cond:
            if not self._closed:
                self._item = item
                self._cond.notify()

    def take(self) -> ConsoleState | None:
        """The next state, or None once closed."""
        with self._cond:
            while self._item is None and not self._closed:
                self._cond.wait()
            if self._closed:
                return None
            item, self._item = self._item, None
            return item

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify_all()
