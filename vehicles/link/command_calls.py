"""The command calls of a link (`link.command`): COMMAND_LONG with its ack, arming, and modes by the
firmware's names, each a few lines over the sans-IO operations of `commands`."""

from __future__ import annotations

from dataclasses import replace

from vehicles.link import commands as cmd
from vehicles.link.errors import CommandRejected
from vehicles.link.operations import Operations
from vehicles.link.protocol import ProtocolTimeouts
from vehicles.link.waits import Vehicles


class CommandCalls:
    """Commands to a link's vehicles. Its ports: the link's `operations` (which run them), its `vehicles`
    (targets, firmware, states) and the protocol `timeouts`."""

    def __init__(self, *, operations: Operations, vehicles: Vehicles, timeouts: ProtocolTimeouts) -> None:
        self._ops, self._vehicles, self._timeouts = operations, vehicles, timeouts

    async def send(self, sysid: int, command: int, *params: float) -> str:
        """Send a COMMAND_LONG and wait for its ACCEPTED ack; CommandRejected/TransferTimeout otherwise."""
        op = cmd.Command(
            command,
            params,
            target=self._vehicles.target(sysid),
            timeouts=self._timeouts,
            reason_wait=self._vehicles.firmware(sysid).reason_wait,
        )
        return await self._ops.run(sysid, op, lock="command")

    async def arm(self, sysid: int, *, force: bool = False) -> int:
        """Arm, retrying refusals up to `timeouts.arm_timeout`; returns the attempts it took."""
        return await self._arm(sysid, True, force, self._timeouts)

    async def disarm(self, sysid: int, *, force: bool = False, retry_for: float | None = None) -> int:
        """Disarm (same retry rules as `arm`; refusals retried for `retry_for` seconds if given)."""
        timeouts = self._timeouts if retry_for is None else replace(self._timeouts, arm_timeout=retry_for)
        return await self._arm(sysid, False, force, timeouts)

    async def _arm(self, sysid: int, arm: bool, force: bool, timeouts: ProtocolTimeouts) -> int:
        op = cmd.Arm(arm, target=self._vehicles.target(sysid), timeouts=timeouts, force=force)
        await self._ops.run(sysid, op, lock="command")
        return op.attempts

    async def set_mode(self, sysid: int, mode: str | int) -> None:
        """Switch to a mode by the firmware's name, the GCS's (ArduPilot's) name for its role, or custom_mode
        number; confirmed by heartbeat."""
        target = self._vehicles.target(sysid)
        state = self._vehicles.registry.known(sysid)  # target() found it
        fw, kind = state.firmware, state.kind

        def name_of(number: int) -> str:
            return fw.mode_name(kind, number)

        number: int | None
        if isinstance(mode, int):
            number, label = mode, name_of(mode)
        else:
            number, label = fw.mode_number(kind, mode), mode.upper()
            if number is None:
                raise CommandRejected(
                    f"vehicle {sysid} ({state.kind}, {state.autopilot_name}) has no mode {mode!r}",
                    origin="set_mode",
                    sysid=sysid,
                )
        op = cmd.SetMode(
            number,
            target=target,
            timeouts=self._timeouts,
            label=label,
            mode_name=name_of,
            params=fw.set_mode_params(number),
            reason_wait=fw.reason_wait,
        )
        await self._ops.run(sysid, op, lock="command")
