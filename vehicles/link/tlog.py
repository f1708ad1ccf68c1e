"""`.tlog` recording as MAVProxy writes it: each frame preceded by its 8-byte big-endian µs timestamp."""

from __future__ import annotations

import os
import struct
from typing import BinaryIO

from vehicles.link.errors import LinkError

_STAMP = struct.Struct(">Q")


class TlogWriter:
    """Appends raw MAVLink frames, in both directions, to a telemetry log that pymavlink can replay."""

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = os.fspath(path)
        try:
            self._file: BinaryIO | None = open(self.path, "ab")  # noqa: SIM115 (kept open for the link's life)
        except OSError as e:
            raise LinkError(f"cannot open tlog {self.path}: {e.strerror}", origin="tlog") from None
        self.frames = 0

    def write(self, frame: bytes, wall_time: float) -> None:
        """Record one frame received or sent at `wall_time` (seconds since the epoch)."""
        if self._file is None:
            return
        self._file.write(_STAMP.pack(int(wall_time * 1e6)) + frame)
        self.frames += 1

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None
