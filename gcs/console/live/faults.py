"""The faults a simulated fleet offers (`gcs demo`): injected on the operator's word, or by the source itself
when a runner record says their moment has come. The source may block (it talks to vehicles), so it is
called in `asyncio.to_thread`, the records one at a time and in order."""

from __future__ import annotations

import asyncio
from dataclasses import replace
from typing import Any, Protocol

from gcs.console.jobs import Job, Jobs
from gcs.console.model import ActionUnavailable, ConsoleActionError, ConsoleState
from gcs.console.state_store import StateStore


class FaultSource(Protocol):
    """Faults a simulated fleet can suffer (`gcs demo`); its calls may block, they run in a thread."""

    def names(self) -> tuple[str, ...]: ...

    def injected(self) -> tuple[str, ...]:
        """The names of the faults injected already (each is injected once)."""
        ...

    def inject(self, name: str, state: ConsoleState) -> str:
        """Apply the fault now; returns what was done, for the log."""
        ...

    def on_record(self, record: dict[str, Any], state: ConsoleState) -> str | None:
        """Every runner record, in order: a line for the log when it does something."""
        ...


class FaultFeed:
    """The console's side of a FaultSource: the operator's injections and the runner's records, off the loop."""

    def __init__(self, store: StateStore, jobs: Jobs, source: FaultSource | None) -> None:
        self.store, self.jobs, self.source = store, jobs, source
        self._records: asyncio.Queue[tuple[dict[str, Any], ConsoleState]] = asyncio.Queue()
        self._job: Job | None = None

    def names(self) -> tuple[str, ...]:
        return self.source.names() if self.source is not None else ()

    def injected(self) -> tuple[str, ...]:
        return self.source.injected() if self.source is not None else ()

    async def inject(self, name: str) -> None:
        source = self.source
        if source is None:
            raise ActionUnavailable("no simulated fleet here: faults are injected in `gcs demo`")
        try:
            text = await asyncio.to_thread(source.inject, name, self.store.state)
        except ValueError as e:  # the stub's own refusals (StubConfigError)
            raise ConsoleActionError(f"fault {name}: {e}") from None
        self._injected(text)

    def on_record(self, record: dict[str, Any], state: ConsoleState) -> None:
        """A runner record, queued for the source (which sees them in order, with the state they made)."""
        if self.source is None:
            return
        if self._job is None or self._job.done():
            self._job = self.jobs.spawn(self._feed(self.source), "faults")
        self._records.put_nowait((record, state))

    async def _feed(self, source: FaultSource) -> None:
        while True:
            record, state = await self._records.get()
            note = await asyncio.to_thread(source.on_record, record, state)
            if note:
                self._injected(note)

    def _injected(self, text: str) -> None:
        injected = self.injected()
        self.store.update(lambda s: replace(s, faults_injected=injected).log("fault", text, "warning"))
