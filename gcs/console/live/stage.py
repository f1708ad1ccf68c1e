"""Where the console's mission is."""

from __future__ import annotations

from enum import StrEnum


class Stage(StrEnum):
    """Where the console's mission is: idle (planned), uploading, on board, running, finished."""

    IDLE = "idle"
    UPLOADING = "uploading"
    ON_BOARD = "on_board"
    RUNNING = "running"
    FINISHED = "finished"
