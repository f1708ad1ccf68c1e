"""The root of the project's error tree, in a module every layer can import without pulling in another
layer (`vehicles.link` needs it, and loading `missions` for it would load the mission-file parser)."""

from __future__ import annotations


class ElaiaError(Exception):
    """Root of every error the GCS raises on purpose; `title` is the one-line heading an operator sees."""

    title = "error"
