"""The MAVLink mission protocol, GCS side, as sans-IO state machines (upload, download, clear).

Each operation is fed decoded messages from its vehicle and the current time, and returns a
`Step` of messages to send and events; `tick(now)` drives the timeouts and retries. Every
message carries `mission_type`, so missions, fences and rally points never get mixed up.
"""

from vehicles.link.mission.read import READ_BACK_MOST, Clear, Download
from vehicles.link.mission.upload import ACCEPTED, TransferStats, Upload, check_numbering

__all__ = ["ACCEPTED", "READ_BACK_MOST", "Clear", "Download", "TransferStats", "Upload", "check_numbering"]
