"""Errors reading or writing mission item files."""

from __future__ import annotations

from elaia.errors import ElaiaError


class ItemsFileError(ElaiaError):
    """A `.waypoints` or `.plan` file that cannot be read or written; says where and what was expected."""

    title = "bad mission items file"

    def __init__(self, source: str, message: str, line: int | None = None) -> None:
        self.source, self.line = source, line
        where = f"{source}:{line}" if line else source
        super().__init__(f"{where}: {message}")
