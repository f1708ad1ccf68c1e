"""MAVLink 2 signing keys: read from a file or ELAIA_SIGNING_KEY, never from a mission file, never shown."""

from __future__ import annotations

import enum
import hashlib
import hmac
import os
import re
import time
from collections.abc import Callable, Hashable, Mapping
from dataclasses import dataclass
from pathlib import Path

from vehicles.link.errors import SigningKeyError

ENV_VAR = "ELAIA_SIGNING_KEY"
_HEX_KEY = re.compile(r"[0-9a-fA-F]{64}")


class SigningKey:
    """A 32-byte MAVLink 2 secret key whose repr and str never reveal it."""

    __slots__ = ("_secret",)

    def __init__(self, secret: bytes) -> None:
        if len(secret) != 32:
            raise SigningKeyError("a MAVLink 2 signing key is 32 bytes", origin="signing")
        self._secret = bytes(secret)

    @classmethod
    def parse(cls, text: str) -> SigningKey:
        """64 hex digits are the key itself; anything else is a passphrase hashed with SHA-256 (as MAVProxy does)."""
        text = text.strip()
        if not text:
            raise SigningKeyError("the signing key is empty", origin="signing")
        if _HEX_KEY.fullmatch(text):
            return cls(bytes.fromhex(text))
        return cls(hashlib.sha256(text.encode("utf-8")).digest())

    @property
    def secret(self) -> bytes:
        return self._secret

    def __repr__(self) -> str:
        return "SigningKey(<redacted>)"

    __str__ = __repr__

    def __eq__(self, other: object) -> bool:
        return isinstance(other, SigningKey) and other._secret == self._secret

    def __hash__(self) -> int:
        return hash(("SigningKey", self._secret))

    def __reduce__(self):
        raise TypeError("signing keys are not pickled")


def load_signing_key(
    path: str | os.PathLike | None = None, environ: Mapping[str, str] | None = None
) -> SigningKey | None:
    """The key from `path` if given, else from $ELAIA_SIGNING_KEY, else None (no signing)."""
    if path is not None:
        try:
            raw = Path(path).read_bytes()
        except OSError as e:
            raise SigningKeyError(
                f"cannot read signing key file {path}: {e.__class__.__name__}", origin="signing"
            ) from None
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError:
            text = None
        if len(raw) == 32 and (text is None or not text.strip().isprintable()):
            return SigningKey(raw)  # the key's 32 bytes themselves (the stub reads such files the same way)
        if text is None:
            raise SigningKeyError(f"cannot read signing key file {path}: not text, and not 32 bytes", origin="signing")
        return SigningKey.parse(text)
    env = os.environ if environ is None else environ
    value = env.get(ENV_VAR)
    return SigningKey.parse(value) if value is not None else None


# -- MAVLink 2 signing on the wire (https://mavlink.io/en/guide/message_signing.html) -------------------------

SIGNING_EPOCH = 1420070400  # 2015-01-01 00:00:00 UTC in Unix seconds: the signing timestamps' origin
NEW_STREAM_WINDOW = 60 * 100_000  # a stream not seen before may be at most one minute behind us (10 µs units)
AHEAD_MOST = 60 * 100_000  # a frame may be at most one minute ahead of our clock: one stamped a day ahead must
# not become the fleet's clock (after it, every frame of the real day would be an old new stream)
SIGNATURE_LEN = 13  # link id (1), timestamp (6), signature (6)
IFLAG_SIGNED = 0x01


def timestamp_of(wall: float) -> int:
    """The signing timestamp of a wall-clock time: 10 µs units since 2015-01-01 UTC."""
    return max(int((wall - SIGNING_EPOCH) * 100_000), 0)


class Rejection(enum.Enum):
    """Why a frame was refused by the signing checks; the value is what the operator reads."""

    BAD_SIGNATURE = "signature rejected"
    REPLAY = "replayed (timestamp not newer than the last of its stream)"
    TOO_OLD = "too old (a new stream more than a minute behind)"
    AHEAD = "stamped more than a minute ahead of our clock"
    UNSIGNED = "unsigned"


@dataclass(kw_only=True)
class RejectCount:
    """Frames of one sysid refused for one reason, and the last address they came from."""

    frames: int = 0
    peer: Hashable | None = None


class SigningState:
    """The signing state of one GCS: the key, our outgoing timestamps, and the incoming streams.

    One instance is shared by every peer of a link (and may be shared by several links), so a frame
    replayed from a new address meets the same stream table as the original: per (link id, sysid,
    compid) the last accepted timestamp, a frame not newer than it refused. A stream never seen is
    accepted if it is at most one minute behind our own timestamp, as the spec says. Streams are
    only created or advanced by frames whose signature verified: a forged frame with a far-future
    timestamp cannot lock the real sender out (pymavlink records the timestamp before it checks).

    Without a key nothing is checked; the state then only remembers which sysids sign, so that a
    vehicle ignoring our unsigned frames can be named as the reason.
    """

    REASONS_KEPT = 256 * len(Rejection)  # bound on the diagnostics: sysids x reasons

    def __init__(
        self,
        key: SigningKey | None,
        *,
        link_id: int = 0,
        allow_unsigned: bool = False,
        wall_clock: Callable[[], float] = time.time,
    ) -> None:
        self.key = key
        self.link_id = link_id & 0xFF
        self.allow_unsigned = allow_unsigned
        self._wall = wall_clock
        self._last = 0  # our timestamp: the last we sent, or the newest we accepted if that is later
        self._streams: dict[tuple[int, int, int], int] = {}
        self.rejected: dict[tuple[int, Rejection], RejectCount] = {}
        self.signed_sysids: set[int] = set()  # sysids heard signing (kept with or without a key)

    @property
    def enabled(self) -> bool:
        return self.key is not None

    def now(self) -> int:
        """Our current timestamp: the clock's, or later if we sent or accepted a later one."""
        return max(self._last, timestamp_of(self._wall()))

    def next_timestamp(self) -> int:
        """A timestamp for one outgoing frame: from the clock, strictly greater than any before."""
        ts = max(self._last + 1, timestamp_of(self._wall()))
        self._last = ts
        return ts

    def sign(self, frame: bytes) -> bytes:
        """`frame` (MAVLink 2, its signed flag set and its CRC computed over it) with the signature appended."""
        assert self.key is not None
        tail = bytes((self.link_id,)) + self.next_timestamp().to_bytes(6, "little")
        return frame + tail + hashlib.sha256(self.key.secret + frame + tail).digest()[:6]

    def check(self, frame: bytes, sysid: int, compid: int) -> Rejection | None:
        """None if the signed `frame` is accepted (its stream advanced), else why it is refused."""
        self.signed_sysids.add(sysid)
        if self.key is None:
            return None
        expected = hashlib.sha256(self.key.secret + frame[:-6]).digest()[:6]
        if not hmac.compare_digest(expected, frame[-6:]):
            return Rejection.BAD_SIGNATURE
        ts = int.from_bytes(frame[-12:-6], "little")
        if ts > timestamp_of(self._wall()) + AHEAD_MOST:
            return Rejection.AHEAD  # refused, not followed: neither its stream nor our clock moves
        stream = (frame[-13], sysid, compid)
        last = self._streams.get(stream)
        if last is not None:
            if ts <= last:
                return Rejection.REPLAY
        elif ts + NEW_STREAM_WINDOW < self.now():
            return Rejection.TOO_OLD
        self._streams[stream] = ts
        if ts > self._last:
            self._last = ts  # the spec: our timestamp follows the newest accepted one
        return None

    def reject(self, sysid: int, why: Rejection, peer: Hashable | None = None) -> None:
        """Count a refused frame for the diagnostics."""
        entry = self.rejected.get((sysid, why))
        if entry is None:
            if len(self.rejected) >= self.REASONS_KEPT:
                return
            entry = self.rejected[(sysid, why)] = RejectCount()
        entry.frames += 1
        entry.peer = peer

    def rejections(self, sysid: int) -> dict[Rejection, RejectCount]:
        """The refused frames of one sysid, by reason."""
        return {why: c for (s, why), c in self.rejected.items() if s == sysid}

    def times(self) -> tuple[int, dict[tuple[int, int, int], int]]:
        """Our timestamp and each stream's last (link id, sysid, compid) -> timestamp: what a restart must keep."""
        return self._last, dict(self._streams)

    def restore(self, ours: int, streams: Mapping[tuple[int, int, int], int]) -> int:
        """Carry on from saved `times()`: a restarted GCS refuses what it refused before it stopped. A saved
        timestamp more than AHEAD_MOST ahead of the clock is dropped (it came from a forged clock); returns
        how many were."""
        bound = timestamp_of(self._wall()) + AHEAD_MOST
        dropped = 0
        for stream, ts in streams.items():
            if ts > bound:
                dropped += 1
            elif ts > self._streams.get(stream, -1):
                self._streams[stream] = ts
        if ours > bound:
            dropped += 1
        elif ours > self._last:
            self._last = ours
        return dropped

    def streams(self) -> int:
        """How many (link id, sysid, compid) streams are tracked."""
        return len(self._streams)
