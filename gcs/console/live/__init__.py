"""The console's live backend (`backend`), the threads' bridge (`bridge`) and the words of the log (`wording`)."""

from gcs.console.live.backend import LiveBackend
from gcs.console.live.bridge import FaultSource
from gcs.console.live.stage import Stage
from gcs.console.live.wording import record_line, repair_summary

__all__ = ["FaultSource", "LiveBackend", "Stage", "record_line", "repair_summary"]
