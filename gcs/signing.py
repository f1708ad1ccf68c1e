"""The `--signing-key FILE` option of the commands that open links (`upload`, `run`, `console`, `demo`)."""

from __future__ import annotations

import argparse

from gcs.arguments import add_signing_argument
from vehicles.link import SigningKey, load_signing_key

__all__ = ["add_signing_argument", "signing_key_from"]


def signing_key_from(args: argparse.Namespace) -> SigningKey | None:
    """The key of --signing-key, else of $ELAIA_SIGNING_KEY, else None; SigningKeyError when unreadable."""
    return load_signing_key(getattr(args, "signing_key", None))
