"""What a vehicle does if this GCS is lost, worded from its failsafe parameters (`gcs.failsafe`), and the
.param files MAVProxy and Mission Planner save (`gcs.param_file`)."""

from __future__ import annotations

import pytest

from gcs.failsafe import ARDUPILOT, ARDUROVER, PX4, names, report
from gcs.param_file import read_param_file
from gcs.usage import UsageError


def test_arducopter_rtl_after_its_timeout_and_nothing_as_a_warning():
    on = {"FS_GCS_ENABLE": 1, "FS_GCS_TIMEOUT": 5.0, "FS_THR_ENABLE": 1, "FENCE_ENABLE": 1, "FENCE_ACTION": 1}
    r = report("a", "ArduPilot", "copter", {**on, "BATT_FS_LOW_ACT": 2, "RTL_ALT": 1500})
    assert r.line == ("a: GCS loss → RTL after 5 s; RC loss → RTL; fence → RTL or land; low battery → RTL; RTL at 15 m")
    assert not r.warning
    off = report("a", "ArduPilot", "copter", {**on, "FS_GCS_ENABLE": 0})
    assert off.warning and off.line.startswith("a: GCS loss → nothing (FS_GCS_ENABLE 0); ")


def test_ardurover_says_fs_action_and_px4_its_own_names():
    r = report("c", "ArduPilot", "rover", {"FS_GCS_ENABLE": 1, "FS_ACTION": 2, "FENCE_ENABLE": 0})
    assert r.gcs_loss == "hold" and "fence → nothing (FENCE_ENABLE 0)" in r.line and not r.warning
    p = report("x", "PX4", "copter", {"NAV_DLL_ACT": 2, "COM_DL_LOSS_T": 10, "GF_ACTION": 5, "NAV_RCL_ACT": 3})
    assert p.line.startswith("x: GCS loss → return after 10 s; RC loss → land; fence → land; low battery → unknown")
    assert report("x", "PX4", "copter", {"NAV_DLL_ACT": 0}).warning
    assert names("PX4", "copter") == PX4 and names("ArduPilot", "copter") == ARDUPILOT
    assert names("ArduPilot", "rover") == ARDUROVER


def test_unread_parameters_are_unknown_and_a_warning():
    r = report("b", "ArduPilot", "copter", dict.fromkeys(ARDUPILOT))
    assert r.warning and r.gcs_loss == "unknown (no FS_GCS_ENABLE on board)"
    odd = report("b", "ArduPilot", "copter", {"FS_GCS_ENABLE": 9})
    assert odd.gcs_loss == "FS_GCS_ENABLE 9" and not odd.warning


def test_param_files_in_both_forms_and_bad_lines_named(tmp_path):
    f = tmp_path / "saved.param"
    f.write_text("# MAVProxy param save\nRTL_ALT         1500.000000\nFS_GCS_ENABLE,1 # Mission Planner\n\n")
    assert read_param_file(f) == {"RTL_ALT": 1500.0, "FS_GCS_ENABLE": 1.0}
    f.write_text("RTL_ALT 1500\nFS_GCS_ENABLE\n")
    with pytest.raises(UsageError, match=r"saved.param:2: expected NAME VALUE or NAME,VALUE, got 'FS_GCS_ENABLE'"):
        read_param_file(f)
    f.write_text("RTL_ALT nan\n")
    with pytest.raises(UsageError, match=r"saved.param:1: RTL_ALT: not a finite number"):
        read_param_file(f)
    f.write_text("RTL_ALT ten\n")
    with pytest.raises(UsageError, match=r"saved.param:1: could not convert"):
        read_param_file(f)
    with pytest.raises(UsageError, match="cannot read"):
        read_param_file(tmp_path / "missing.param")
