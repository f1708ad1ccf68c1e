"""MAVLink 2 signing keys: read from a file or ELAIA_SIGNING_KEY, never from a mission file, never shown."""

from __future__ import annotations

import hashlib
import os
import re
from collections.abc import Mapping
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


def load_signing_key(path: str | os.PathLike | None = None,
                     environ: Mapping[str, str] | None = None) -> SigningKey | None:
    """The key from `path` if given, else from $ELAIA_SIGNING_KEY, else None (no signing)."""
    if path is not None:
        try:
            text = Path(path).read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as e:
            raise SigningKeyError(f"cannot read signing key file {path}: {e.__class__.__name__}",
                                  origin="signing") from None
        return SigningKey.parse(text)
    env = os.environ if environ is None else environ
    value = env.get(ENV_VAR)
    return SigningKey.parse(value) if value is not None else None
