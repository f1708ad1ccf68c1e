"""The `--signing-key FILE` option of the commands that open links (`upload`, `run`, `console`, `demo`)."""

from __future__ import annotations

import argparse

from vehicles.link import SigningKey, load_signing_key
from vehicles.link.signing import ENV_VAR


def add_signing_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--signing-key",
        metavar="FILE",
        help=f"MAVLink 2 signing key file (64 hex digits, or a passphrase hashed with SHA-256 as "
        f"MAVProxy does, or the 32 bytes); else ${ENV_VAR}; else no signing",
    )


def signing_key_from(args: argparse.Namespace) -> SigningKey | None:
    """The key of --signing-key, else of $ELAIA_SIGNING_KEY, else None; SigningKeyError when unreadable."""
    return load_signing_key(getattr(args, "signing_key", None))
