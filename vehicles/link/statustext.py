"""STATUSTEXT chunks (MAVLink 2 `id` and `chunk_seq`) joined into texts: O(1) per chunk, bounded per vehicle."""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, field

CHUNK_WAIT = 2.0  # seconds a chunked STATUSTEXT waits for its last chunk before it is shown as it stands
STATUSTEXT_LEN = 50  # a chunk this long may go on in the next one
PENDING_PER_SYSID = 16  # texts of one vehicle waiting for their next chunk; past it the oldest is shown as it stands
CHUNKS_PER_TEXT = 32  # chunks one text may have (1,600 characters); past it, it is shown as it stands

_Key = tuple[int, int, int]  # (sysid, compid, id)


@dataclass(frozen=True, kw_only=True)
class Joined:
    """A whole text (or one shown as it stands: its last chunk lost, or over a bound)."""

    sysid: int
    compid: int
    severity: int
    text: str
    time: float  # its first chunk's


@dataclass(kw_only=True)
class _Pending:
    first: float
    severity: int
    parts: list[str] = field(default_factory=list)


class ChunkedTexts:
    """The texts waiting for their next chunk. Pending texts are kept in the order their first chunk came (the
    link's clock only goes on), so the ones waited for too long are at the front: no scan of them all."""

    def __init__(self) -> None:
        self._pending: OrderedDict[_Key, _Pending] = OrderedDict()
        self._of: dict[int, OrderedDict[_Key, None]] = {}  # sysid -> its pending keys, oldest first

    def pending(self, sysid: int | None = None) -> int:
        """How many texts wait for a chunk (of one vehicle, or all)."""
        return len(self._pending) if sysid is None else len(self._of.get(sysid, ()))

    def feed(self, sysid: int, compid: int, chunk_id: int, severity: int, text: str, now: float) -> list[Joined]:
        """One STATUSTEXT: the texts it completes, after those whose wait is over."""
        out = []
        while self._pending:
            key, oldest = next(iter(self._pending.items()))
            if now - oldest.first <= CHUNK_WAIT:
                break
            out.append(self._pop(key))
        if not chunk_id:
            out.append(Joined(sysid=sysid, compid=compid, severity=severity, text=text, time=now))
            return out
        key = (sysid, compid, chunk_id)
        pending = self._pending.get(key)
        if pending is None:
            mine = self._of.setdefault(sysid, OrderedDict())
            if len(mine) >= PENDING_PER_SYSID:
                out.append(self._pop(next(iter(mine))))
            pending = self._pending[key] = _Pending(first=now, severity=severity)
            mine[key] = None
        pending.parts.append(text)
        if len(text) < STATUSTEXT_LEN or len(pending.parts) >= CHUNKS_PER_TEXT:
            out.append(self._pop(key))
        return out

    def _pop(self, key: _Key) -> Joined:
        pending = self._pending.pop(key)
        mine = self._of[key[0]]
        del mine[key]
        if not mine:
            del self._of[key[0]]
        return Joined(
            sysid=key[0], compid=key[1], severity=pending.severity, text="".join(pending.parts), time=pending.first
        )
