"""The console's live backend (`backend`, a facade over parts that own their state) and the words of the log."""

from gcs.console.live.backend import LiveBackend
from gcs.console.live.faults import FaultSource
from gcs.console.live.stage import Stage
from gcs.console.live.wording import record_line, repair_summary

__all__ = ["FaultSource", "LiveBackend", "Stage", "record_line", "repair_summary"]
