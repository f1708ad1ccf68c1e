"""A mode change the vehicle does not make names the modes its firmware's way, never as raw custom_mode numbers."""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from tests.unit.test_link_pairs import TARGET, FakeVehicle, LossyNet, fleet_link, outcome, run_pair
from vehicles.firmware import ARDUPILOT
from vehicles.link import TransferTimeout
from vehicles.link import commands as cmd
from vehicles.link.protocol import Failed, ProtocolTimeouts

QUICK = ProtocolTimeouts(ack_timeout=0.2, retries=2)


def stubborn(vehicle: FakeVehicle) -> FakeVehicle:
    """A vehicle that hears every mode change and stays where it is (as a refused switch without an ack)."""
    orig_receive, orig_command = vehicle.receive, vehicle._command
    vehicle.receive = lambda msg, now: [] if msg.get_type() == "SET_MODE" else orig_receive(msg, now)
    vehicle._command = lambda msg, now: [] if msg.command == mavlink.MAV_CMD_DO_SET_MODE else orig_command(msg, now)
    return vehicle


def test_the_operation_names_the_mode_it_is_still_in_with_the_name_it_is_given():
    vehicle = stubborn(FakeVehicle())
    vehicle.custom_mode = 5  # LOITER on a copter
    op = cmd.SetMode(3, target=TARGET, timeouts=QUICK, mode_name=lambda n: ARDUPILOT.mode_name("copter", n))
    failed = outcome(run_pair(op, vehicle, LossyNet(3))[0])
    assert isinstance(failed, Failed) and failed.kind == "timeout"
    assert failed.message == "vehicle 1 did not switch to mode AUTO (still in mode LOITER)"


@pytest.mark.parametrize(
    ("mav_type", "kind_mode", "stays", "said"),
    [
        (mavlink.MAV_TYPE_QUADROTOR, "AUTO", 5, "LOITER"),
        (mavlink.MAV_TYPE_GROUND_ROVER, "AUTO", 4, "HOLD"),  # 4 is GUIDED on a copter, HOLD on a rover
    ],
)
async def test_the_link_names_modes_by_the_vehicles_firmware_and_kind(mav_type, kind_mode, stays, said):
    vehicle = stubborn(FakeVehicle(sysid=2, mav_type=mav_type))
    vehicle.custom_mode = stays
    async with fleet_link([vehicle], timeouts=QUICK) as link:
        await link.wait_vehicle(2, timeout=20)
        with pytest.raises(TransferTimeout) as by_name:
            await link.set_mode(2, kind_mode.lower())
        assert str(by_name.value) == f"vehicle 2 did not switch to mode {kind_mode} (still in mode {said})"
        with pytest.raises(TransferTimeout) as by_number:
            await link.set_mode(2, 10 if mav_type == mavlink.MAV_TYPE_GROUND_ROVER else 3)
        assert str(by_number.value) == f"vehicle 2 did not switch to mode AUTO (still in mode {said})"
