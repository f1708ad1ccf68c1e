"""The parameter calls of a link (`link.params`): read, set and list a vehicle's parameters over the sans-IO
operations of `params`, each value decoded the way its firmware encodes it."""

from __future__ import annotations

from collections.abc import Iterable

from vehicles.link.errors import CommandRejected
from vehicles.link.operations import Operations
from vehicles.link.params import ListParams, ParamValue, ReadParams, SetParam
from vehicles.link.protocol import ProtocolTimeouts
from vehicles.link.waits import Vehicles


class ParamCalls:
    """Parameters of a link's vehicles. Its ports: the link's `operations`, its `vehicles` (targets,
    firmware) and the protocol `timeouts`."""

    def __init__(self, *, operations: Operations, vehicles: Vehicles, timeouts: ProtocolTimeouts) -> None:
        self._ops, self._vehicles, self._timeouts = operations, vehicles, timeouts

    def _bytewise(self, sysid: int) -> bool:
        # PX4 copies an integer's bytes into PARAM_VALUE's float; ArduPilot casts it
        return self._vehicles.firmware(sysid).name == "PX4"

    async def read(self, sysid: int, names: Iterable[str], *, tries: int = 3) -> dict[str, ParamValue | None]:
        """The named parameters (None for a name the vehicle did not answer for in `tries` asks)."""
        op = ReadParams(
            names,
            target=self._vehicles.target(sysid),
            timeouts=self._timeouts,
            bytewise=self._bytewise(sysid),
            tries=tries,
        )
        return await self._ops.run(sysid, op, lock="param")

    async def get(self, sysid: int, name: str) -> ParamValue:
        """One parameter; CommandRejected when the vehicle has none of that name."""
        got = (await self.read(sysid, (name,)))[name.upper()]
        if got is None:
            raise CommandRejected(f"vehicle {sysid} has no parameter {name.upper()}", origin="param", sysid=sysid)
        return got

    async def set(self, sysid: int, name: str, value: float) -> ParamValue:
        """Set a parameter (its type read first, as PARAM_SET needs it); the value in force after."""
        now = await self.get(sysid, name)
        op = SetParam(
            now.name,
            value,
            now.type,
            target=self._vehicles.target(sysid),
            timeouts=self._timeouts,
            bytewise=self._bytewise(sysid),
        )
        return await self._ops.run(sysid, op, lock="param")

    async def list(self, sysid: int) -> dict[str, ParamValue]:
        """Every parameter of the vehicle, by name (PARAM_REQUEST_LIST, the missing ones asked by index)."""
        op = ListParams(target=self._vehicles.target(sysid), timeouts=self._timeouts, bytewise=self._bytewise(sysid))
        return await self._ops.run(sysid, op, lock="param")
