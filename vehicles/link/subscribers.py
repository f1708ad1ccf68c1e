"""Who listens to a link: each subscriber a bounded queue of what the link hears and does."""

from __future__ import annotations

import asyncio
from collections.abc import AsyncGenerator
from typing import Any


class Subscribers:
    """The link's subscribers; one that stops reading loses events (counted in `dropped`), never stalls the link."""

    def __init__(self) -> None:
        self._queues: set[asyncio.Queue] = set()
        self.dropped = 0

    def __bool__(self) -> bool:
        """Anyone listening: when nobody is, no event objects are made (the upload hot path)."""
        return bool(self._queues)

    def publish(self, item: Any) -> None:
        for queue in self._queues:
            if queue.maxsize == 0 or queue.qsize() < queue.maxsize:
                queue.put_nowait(item)
            else:
                self.dropped += 1

    async def stream(self, maxsize: int = 10000) -> AsyncGenerator[Any, None]:
        """Everything published from now on; leaving the loop (under `contextlib.aclosing`) unsubscribes."""
        queue: asyncio.Queue = asyncio.Queue(maxsize)
        self._queues.add(queue)
        try:
            while True:
                yield await queue.get()
        finally:
            self._queues.discard(queue)
