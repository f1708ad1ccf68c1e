"""Measuring what a link's vehicles send: bytes and messages per second per sysid, from the link's taps."""

from __future__ import annotations

import asyncio
import collections
import time
from dataclasses import dataclass, field


@dataclass(kw_only=True)
class Received:
    """Bytes and frames a link heard per sysid over `seconds` wall seconds (per message type too)."""

    seconds: float = 0.0
    bytes: collections.Counter = field(default_factory=collections.Counter)
    kinds: dict[int, collections.Counter] = field(default_factory=lambda: collections.defaultdict(collections.Counter))

    def rate(self, sysid: int) -> float:
        """Bytes per second from `sysid`."""
        return self.bytes[sysid] / self.seconds

    def hz(self, sysid: int, kind: str) -> float:
        return self.kinds[sysid][kind] / self.seconds

    def table(self, sysid: int) -> str:
        return ", ".join(f"{k} {n / self.seconds:.2f} Hz" for k, n in self.kinds[sysid].most_common())


async def listen(link, seconds: float) -> Received:
    """What `link` hears in the next `seconds` wall seconds."""
    got = Received()

    def tap(msg) -> None:
        got.bytes[msg.get_srcSystem()] += len(msg.get_msgbuf())
        got.kinds[msg.get_srcSystem()][msg.get_type()] += 1

    link.taps.append(tap)
    start = time.monotonic()
    try:
        await asyncio.sleep(seconds)
    finally:
        link.taps.remove(tap)
    got.seconds = time.monotonic() - start
    return got
