"""Which systems a vehicle obeys: its own components and its ground station, as ArduPilot does with
MAV_GCS_SYSID (SYSID_MYGCS before 4.7) when MAV_OPTIONS bit 0 (SYSID_ENFORCE before) is set.

ArduPilot's `GCS_MAVLINK::accept_packet` takes a packet from its own sysid or from a GCS sysid and, when
enforcing, drops any other silently (no ACK, no answer): a command to arm, change mode or clear the
mission from sysid 254 does nothing. Out of the box it enforces nothing; the stub enforces by default,
so that an address posing as another GCS sysid cannot fly a vehicle (give `gcs_sysids=None` for
ArduPilot's default). The transport keeps a sysid to the address it was first heard from.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable

from sitl_stub.faults import StubConfigError

log = logging.getLogger("sitl_stub.gcs_filter")

GCS_SYSID = 255  # MAV_GCS_SYSID's default: QGroundControl, Mission Planner, MAVProxy, pymavlink


def gcs_sysids(value: Iterable[int] | None) -> frozenset[int] | None:
    """The GCS sysids a vehicle obeys, checked (None: any)."""
    if value is None:
        return None
    ids = frozenset(value)
    bad = sorted(i for i in ids if not isinstance(i, int) or not 1 <= i <= 255)
    if bad or not ids:
        raise StubConfigError(f"GCS sysids must be 1..255 (at least one), got {sorted(ids, key=str)!r}")
    return ids


class GcsFilter:
    """Obeys the vehicle's own sysid and its GCS sysids; counts (and logs once) the others it ignores."""

    def __init__(self, own: int, gcs: frozenset[int] | None) -> None:
        self.own = own
        self.gcs = gcs
        self.ignored: dict[int, int] = {}  # sysid -> frames ignored

    def obeys(self, sysid: int) -> bool:
        """Whether a frame from `sysid` is acted on."""
        if self.gcs is None or sysid == self.own or sysid in self.gcs:
            return True
        if sysid not in self.ignored:
            log.warning("vehicle %d ignores sysid %d: not its GCS (%s)", self.own, sysid, sorted(self.gcs))
        self.ignored[sysid] = self.ignored.get(sysid, 0) + 1
        return False
