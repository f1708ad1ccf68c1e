"""A command-line argument that is wrong: the CLI prints it naming the flag, exit 2 (argparse's own code)."""

from __future__ import annotations

from elaia.errors import ElaiaError


class UsageError(ElaiaError):
    """A flag's value that cannot be used; the message begins with the flag (`--link a: …`)."""

    title = "usage"
