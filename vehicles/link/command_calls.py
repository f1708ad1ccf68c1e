"""The command calls of `Link`: COMMAND_LONG with its ack, current item, mission start, pause, arm, modes by
the firmware's names. A mixin of `Link`."""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from vehicles.link import commands as cmd
from vehicles.link.errors import CommandRejected


class CommandCalls:
    """Commands of a `Link` (which runs them: `run`, `target`, `firmware`, `registry`)."""

    async def command(self, sysid: int, command: int, *params: float) -> str:
        """Send a COMMAND_LONG and wait for its ACCEPTED ack; CommandRejected/TransferTimeout otherwise."""
        return await self.run(
            sysid,
            cmd.Command(
                command,
                params,
                target=self.target(sysid),
                timeouts=self.timeouts,
                reason_wait=self.firmware(sysid).reason_wait,
            ),
            lock="command",
        )

    async def set_current(self, sysid: int, seq: int) -> None:
        """Make `seq` (the plan's number) the current mission item, confirmed by MISSION_CURRENT."""
        state = self.registry.get(sysid)
        fw = self.firmware(sysid)
        await self.run(
            sysid,
            cmd.SetCurrent(
                seq,
                target=self.target(sysid),
                timeouts=self.timeouts,
                offset=fw.seq_offset,
                before=state.current_seq if state is not None else None,
                legacy=not fw.set_current_command,
            ),
            lock="command",
        )

    async def jump(self, sysid: int, seq: int) -> None:
        """Make `seq` (the plan's number) current, acknowledged: MAV_CMD_DO_SET_MISSION_CURRENT, falling back
        to MISSION_SET_CURRENT where that command is unsupported. Past a hold the next item is often a DO
        command (camera, relay) the autopilot runs at once, so MISSION_CURRENT may never show it. A firmware
        known to lack the command (PX4) is not asked it: each refusal would cost its `reason_wait`."""
        if not self.firmware(sysid).set_current_command:
            await self.set_current(sysid, seq)
            return
        try:
            await self.command(sysid, mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, seq - self.firmware(sysid).seq_offset, 0)
        except CommandRejected as e:
            if e.result != "MAV_RESULT_UNSUPPORTED":
                raise
            await self.set_current(sysid, seq)

    async def start_mission(self, sysid: int, first: int = 0, last: int = 0) -> None:
        """MAV_CMD_MISSION_START (the vehicle must be armed, in AUTO for ArduPilot); first/last: the vehicle's numbers."""
        await self.command(sysid, mavlink.MAV_CMD_MISSION_START, first, last)

    async def pause(self, sysid: int) -> None:
        """Hold the vehicle where it is (MAV_CMD_DO_PAUSE_CONTINUE 0)."""
        await self.command(sysid, mavlink.MAV_CMD_DO_PAUSE_CONTINUE, 0)

    async def resume(self, sysid: int) -> None:
        """Continue the mission after a pause (MAV_CMD_DO_PAUSE_CONTINUE 1)."""
        await self.command(sysid, mavlink.MAV_CMD_DO_PAUSE_CONTINUE, 1)

    async def arm(self, sysid: int, *, force: bool = False) -> int:
        """Arm, retrying refusals up to `timeouts.arm_timeout`; returns the attempts it took."""
        op = cmd.Arm(True, target=self.target(sysid), timeouts=self.timeouts, force=force)
        await self.run(sysid, op, lock="command")
        return op.attempts

    async def disarm(self, sysid: int, *, force: bool = False) -> int:
        """Disarm (same retry rules as `arm`)."""
        op = cmd.Arm(False, target=self.target(sysid), timeouts=self.timeouts, force=force)
        await self.run(sysid, op, lock="command")
        return op.attempts

    async def set_mode(self, sysid: int, mode: str | int) -> None:
        """Switch to a mode by the firmware's name, the GCS's (ArduPilot's) name for its role, or custom_mode
        number; confirmed by heartbeat."""
        target = self.target(sysid)
        state = self.registry.get(sysid)
        fw, kind = state.firmware, state.kind

        def name_of(number: int) -> str:
            return fw.mode_name(kind, number)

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
        await self.run(
            sysid,
            cmd.SetMode(
                number,
                target=target,
                timeouts=self.timeouts,
                label=label,
                mode_name=name_of,
                params=fw.set_mode_params(number),
                reason_wait=fw.reason_wait,
            ),
            lock="command",
        )
