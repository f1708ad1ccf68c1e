"""The pre-flight check of the failsafe and fence parameters: read from each vehicle, said in one line each."""

from __future__ import annotations

from gcs.failsafe import FailsafeReport, names, report
from vehicles.link import LinkError


async def failsafes(link, sysid: int, vehicle: str, kind: str) -> FailsafeReport:
    """Read the failsafe parameters of `vehicle`'s firmware and say what it will do if this GCS is lost; a
    link error makes every value unknown (and the report a warning), never a failed start."""
    firmware = link.vehicles.firmware(sysid).name
    wanted = names(firmware, kind)
    try:
        got = await link.params.read(sysid, wanted)
        values = {n: (None if got.get(n) is None else got[n].value) for n in wanted}
    except LinkError:
        values = dict.fromkeys(wanted)
    return report(vehicle, firmware, kind, values)
