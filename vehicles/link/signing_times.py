"""The signing timestamps kept across restarts (the spec: saved at least once a minute, and on exit), in a
small JSON file of their own: a restarted GCS then refuses the replays it refused before it stopped."""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import os
from collections.abc import AsyncIterator
from pathlib import Path

from vehicles.link.errors import SigningKeyError
from vehicles.link.signing import SigningState

SAVE_EVERY = 30.0  # seconds between two saves while a run goes on (the spec asks at least once a minute)
_MOST = (1 << 48) - 1  # a signing timestamp is 48 bits
log = logging.getLogger("vehicles.link")


def save_times(state: SigningState, path: str | os.PathLike) -> None:
    """Write `state`'s timestamps to `path` whole or not at all (a temporary file moved over it)."""
    ours, streams = state.times()
    body = {"timestamp": ours, "streams": [[*stream, ts] for stream, ts in sorted(streams.items())]}
    target = Path(path)
    tmp = target.with_name(target.name + ".tmp")
    tmp.write_text(json.dumps(body), encoding="utf-8")
    os.replace(tmp, target)


def load_times(state: SigningState, path: str | os.PathLike) -> int:
    """Restore `state` from `path` (nothing to do if it does not exist); SigningKeyError if it is not a file
    these functions wrote. Returns how many timestamps were dropped for being ahead of the clock."""
    target = Path(path)
    if not target.exists():
        return 0
    try:
        body = json.loads(target.read_text(encoding="utf-8"))
        ours = _stamp(body["timestamp"])
        streams = {}
        for entry in body["streams"]:
            link_id, sysid, compid, ts = entry
            if not all(isinstance(b, int) and 0 <= b <= 255 for b in (link_id, sysid, compid)):
                raise ValueError(f"bad stream {entry!r}")
            streams[(link_id, sysid, compid)] = _stamp(ts)
    except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError) as e:
        raise SigningKeyError(
            f"signing timestamps {target}: not readable ({e.__class__.__name__}: {e}); remove it to start afresh "
            "(replays up to a minute old are then taken once)",
            origin="signing",
        ) from None
    dropped = state.restore(ours, streams)
    if dropped:
        log.warning("signing timestamps %s: %d stamped more than a minute ahead of the clock, dropped", target, dropped)
    return dropped


def _stamp(value) -> int:
    if not isinstance(value, int) or isinstance(value, bool) or not 0 <= value <= _MOST:
        raise ValueError(f"not a signing timestamp: {value!r}")
    return value


@contextlib.asynccontextmanager
async def kept_times(state: SigningState, path: str | os.PathLike, every: float = SAVE_EVERY) -> AsyncIterator[None]:
    """Restore `state` from `path`, save it every `every` seconds while inside, and once more on the way out."""
    load_times(state, path)

    async def saver() -> None:
        while True:
            await asyncio.sleep(every)
            _save_logged(state, path)

    task = asyncio.get_running_loop().create_task(saver())
    try:
        yield
    finally:
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await task
        _save_logged(state, path)


def _save_logged(state: SigningState, path: str | os.PathLike) -> None:
    """Save; a full or read-only disk is a warning, not the end of the run (the timestamps in memory hold)."""
    try:
        save_times(state, path)
    except OSError as e:
        log.warning("cannot save the signing timestamps to %s: %s", path, e)
