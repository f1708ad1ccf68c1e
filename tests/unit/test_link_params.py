"""The PARAM protocol's sans-IO operations (`vehicles.link.params`) against the stub's own vehicle, on a
perfect and a lossy link, and `link.params` over the pair's in-memory transport; PX4's bytewise values."""

from __future__ import annotations

import asyncio

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from tests.unit.test_link_pairs import LOSSY, TARGET, LossyNet, StubPeer, fleet_link, outcome, run_ok, run_pair
from vehicles.link import CommandRejected
from vehicles.link.params import ListParams, ReadParams, SetParam, decode, encode
from vehicles.link.protocol import Done, Failed

INT16 = mavlink.MAV_PARAM_TYPE_INT16


@pytest.mark.parametrize("seed", range(5))
def test_read_set_and_list_complete_under_loss_duplicates_and_reordering(seed):
    v = StubPeer()
    got = run_ok(ReadParams(["RTL_ALT", "wpnav_speed", "FS_GCS_ENABLE"], target=TARGET), v, seed, **LOSSY)
    assert got["RTL_ALT"].value == 1500 and got["RTL_ALT"].type == INT16
    assert got["WPNAV_SPEED"].value == pytest.approx(v.sim.parts.body.cruise * 100)
    assert got["FS_GCS_ENABLE"] is None  # the stub has none: ArduPilot does not answer for it either
    done = run_ok(SetParam("WPNAV_SPEED", 700, mavlink.MAV_PARAM_TYPE_REAL32, target=TARGET), v, seed, **LOSSY)
    assert done.value == 700 and v.sim.parts.body.cruise == pytest.approx(7.0)
    every = run_ok(ListParams(target=TARGET), v, seed, **LOSSY)
    assert len(every) == len(v.sim.params.params) and every["WPNAV_SPEED"].value == 700


def test_a_value_the_vehicle_keeps_is_a_refusal_and_silence_a_time_out():
    v = StubPeer()
    kept = outcome(run_pair(SetParam("RTL_ALT", 2000, INT16, target=TARGET), v, LossyNet(0))[0])
    assert isinstance(kept, Failed) and kept.kind == "rejected"
    assert kept.message == "vehicle 1 kept RTL_ALT = 1500 (asked 2000)"
    v.alive = False
    silent, took = run_pair(SetParam("RTL_ALT", 2000, INT16, target=TARGET), v, LossyNet(0))
    assert outcome(silent).kind == "timeout" and took == pytest.approx(9.0, abs=0.1)  # 6 PARAM_SET, 1.5 s apart
    unanswered, took = run_pair(ReadParams(["RTL_ALT"], target=TARGET, tries=3), v, LossyNet(0))
    assert isinstance(outcome(unanswered), Done) and outcome(unanswered).value == {"RTL_ALT": None}
    assert took == pytest.approx(0.75, abs=0.05)  # three asks, 0.25 s apart: not a long wait before start


def test_bad_names_and_values_are_refused_before_anything_is_sent():
    with pytest.raises(ValueError, match="not a parameter name"):
        ReadParams(["RTL ALT"], target=TARGET)
    with pytest.raises(ValueError, match="not a parameter name"):
        ReadParams(["A" * 17], target=TARGET)
    with pytest.raises(ValueError, match="finite"):
        SetParam("RTL_ALT", float("nan"), INT16, target=TARGET)


def test_px4_values_are_bytewise_and_ardupilot_values_cast():
    # PX4 copies an INT32's bytes into the float: 2 (Return) is a denormal float, not 2.0
    wire = encode(2, mavlink.MAV_PARAM_TYPE_INT32, bytewise=True)
    assert wire != 2.0 and decode(wire, mavlink.MAV_PARAM_TYPE_INT32, bytewise=True) == 2
    assert decode(encode(-5, INT16, bytewise=True), INT16, bytewise=True) == -5
    assert decode(2.0, mavlink.MAV_PARAM_TYPE_INT32, bytewise=False) == 2
    assert decode(10.5, mavlink.MAV_PARAM_TYPE_REAL32, bytewise=True) == 10.5


def test_link_params_get_set_list_and_a_missing_name():
    async def body():
        async with fleet_link([StubPeer(sysid=3)]) as link:
            await link.vehicles.wait(3, timeout=10)
            rtl = await link.params.get(3, "RTL_ALT")
            changed = await link.params.set(3, "DISARM_DELAY", 4)
            every = await link.params.list(3)
            with pytest.raises(CommandRejected, match="vehicle 3 has no parameter FS_GCS_ENABLE"):
                await link.params.get(3, "FS_GCS_ENABLE")
            return rtl, changed, every

    rtl, changed, every = asyncio.run(body())
    assert rtl.value == 1500 and changed.value == 4 and every["DISARM_DELAY"].value == 4
    assert every["MAV_SYSID"].value == 3
