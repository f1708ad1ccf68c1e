"""The mission's links for the console: opened once (a job on the loop), shared by every run and by the
safety keys, closed once when the console closes."""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Mapping
from typing import Any

from gcs.console.model import ConsoleActionError
from gcs.console.state_store import StateStore
from gcs.execution.runner import RunConfig
from gcs.links import open_fleet_links
from gcs.safety_link import FleetSafety
from vehicles.link import Link

READY_S = 10.0  # wall seconds an action waits for the links to open before saying none is


class FleetLinks:
    """URL -> open link of the mission; `links` is filled in place (a Runner and FleetSafety hold it)."""

    def __init__(self, store: StateStore, config: RunConfig) -> None:
        self.store, self.config = store, config
        self.links: dict[str, Link] = {}
        self._stack = contextlib.AsyncExitStack()
        self._opened = asyncio.Event()

    async def open(self) -> None:
        """Open every link of the mission; one that cannot open is said in the log and left out."""
        log = self.store.log
        try:
            self.links.update(
                await open_fleet_links(
                    self._stack,
                    self.store.state.mission,
                    timeouts=self.config.timeouts,
                    tlog_dir=self.config.tlog_dir,
                    signing_key=self.config.signing_key,
                    on_error=lambda url, e: log("link", f"{url}: cannot open: {e}", "error"),
                    on_open=lambda url: log("link", f"{url} open, waiting for heartbeats"),
                )
            )
        finally:
            self._opened.set()

    async def ready(self) -> dict[str, Link]:
        """The open links, once they have been opened; ConsoleActionError when none could be."""
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(self._opened.wait(), READY_S)
        if not self.links:
            raise ConsoleActionError("no link is open (see the log)")
        return self.links

    def safety(self) -> FleetSafety:
        """Hold / RTL / land / disarm straight over the links (no run, or a run that has ended)."""

        def teams() -> Mapping[str, Any]:
            h = self.store.state.hierarchy
            return getattr(h, "subteams", {}) if h is not None else {}

        return FleetSafety(self.store.state.mission, self.links, subteams=teams)

    async def close(self) -> None:
        await self._stack.aclose()
        self.links.clear()
