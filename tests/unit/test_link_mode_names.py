"""A mode change the vehicle does not make names the modes its firmware's way, never as raw custom_mode numbers."""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from tests.unit.test_link_pairs import TARGET, LossyNet, StubPeer, fleet_link, outcome, run_pair
from vehicles.firmware import ARDUPILOT
from vehicles.link import TransferTimeout
from vehicles.link import commands as cmd
from vehicles.link.protocol import Failed, ProtocolTimeouts

QUICK = ProtocolTimeouts(ack_timeout=0.6, retries=2)  # long enough for the 1 Hz heartbeat to say where it stays


def stubborn(vehicle: StubPeer, mode: int) -> StubPeer:
    """A vehicle in `mode` that hears every mode change and stays there (as a refused switch without an ack)."""
    vehicle.sim.parts.modes.mode = mode
    orig = vehicle.receive

    def deaf(msg, now):
        if msg.get_type() == "SET_MODE" or getattr(msg, "command", None) == mavlink.MAV_CMD_DO_SET_MODE:
            return []
        return orig(msg, now)

    vehicle.receive = deaf
    return vehicle


def test_the_operation_names_the_mode_it_is_still_in_with_the_name_it_is_given():
    vehicle = stubborn(StubPeer(), 5)  # LOITER on a copter
    op = cmd.SetMode(3, target=TARGET, timeouts=QUICK, mode_name=lambda n: ARDUPILOT.mode_name("copter", n))
    failed = outcome(run_pair(op, vehicle, LossyNet(3))[0])
    assert isinstance(failed, Failed) and failed.kind == "timeout"
    assert failed.message == "vehicle 1 did not switch to mode AUTO (still in mode LOITER)"


@pytest.mark.parametrize(
    ("kind", "kind_mode", "stays", "said"),
    [
        ("copter", "AUTO", 5, "LOITER"),
        ("rover", "AUTO", 4, "HOLD"),  # 4 is GUIDED on a copter, HOLD on a rover
    ],
)
async def test_the_link_names_modes_by_the_vehicles_firmware_and_kind(kind, kind_mode, stays, said):
    vehicle = stubborn(StubPeer(sysid=2, kind=kind), stays)
    async with fleet_link([vehicle], timeouts=QUICK) as link:
        await link.vehicles.wait(2, timeout=20)
        with pytest.raises(TransferTimeout) as by_name:
            await link.command.set_mode(2, kind_mode.lower())
        assert str(by_name.value) == f"vehicle 2 did not switch to mode {kind_mode} (still in mode {said})"
        with pytest.raises(TransferTimeout) as by_number:
            await link.command.set_mode(2, 10 if kind == "rover" else 3)
        assert str(by_number.value) == f"vehicle 2 did not switch to mode AUTO (still in mode {said})"
