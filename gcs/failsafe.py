"""What a vehicle will do if this GCS is lost, from the failsafe and fence parameters its firmware uses.

Pure: given the values read (None for a parameter the vehicle did not answer for), one line per vehicle,
e.g. `a: GCS loss → RTL after 5 s; RC loss → RTL; fence → RTL or land; low battery → land`."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

# the parameters read before start, per firmware and kind: a name the vehicle lacks costs three asks
ARDUPILOT = (
    "FS_GCS_ENABLE",
    "FS_GCS_TIMEOUT",
    "FS_THR_ENABLE",
    "FENCE_ENABLE",
    "FENCE_ACTION",
    "BATT_FS_LOW_ACT",
    "RTL_ALT",
)
ARDUROVER = ("FS_GCS_ENABLE", "FS_GCS_TIMEOUT", "FS_ACTION", "FENCE_ENABLE", "FENCE_ACTION", "BATT_FS_LOW_ACT")
PX4 = ("NAV_DLL_ACT", "COM_DL_LOSS_T", "GF_ACTION", "COM_LOW_BAT_ACT", "NAV_RCL_ACT")

# ArduCopter's values (parameter docs, 4.5-4.7)
_COPTER_GCS = {
    0: None,
    1: "RTL",
    2: "RTL (continues an AUTO mission)",
    3: "SmartRTL or RTL",
    4: "SmartRTL or land",
    5: "land",
    6: "DO_LAND_START or RTL",
    7: "brake or land",
}
_COPTER_THR = {**_COPTER_GCS, 3: "land", 4: "SmartRTL or RTL", 5: "SmartRTL or land"}
_COPTER_FENCE = {0: "report only", 1: "RTL or land", 2: "land", 3: "SmartRTL or RTL or land", 4: "brake or land"}
_COPTER_BATT = {0: None, 1: "land", 2: "RTL", 3: "SmartRTL or RTL", 4: "SmartRTL or land", 5: "terminate"}
# ArduRover's: FS_GCS_ENABLE only switches the failsafe on; FS_ACTION says what it does
_ROVER_ACTION = {0: None, 1: "RTL", 2: "hold", 3: "SmartRTL or RTL", 4: "SmartRTL or hold"}
_ROVER_FENCE = {0: "report only", 1: "RTL or hold", 2: "hold", 3: "SmartRTL or RTL or hold", 4: "SmartRTL or hold"}
_ROVER_BATT = {0: None, 1: "RTL", 2: "hold", 3: "SmartRTL or RTL", 4: "SmartRTL or hold", 5: "terminate"}
# PX4's (parameter reference, v1.14-1.16)
_PX4_LOSS = {0: None, 1: "hold", 2: "return", 3: "land", 5: "terminate", 6: "disarm"}
_PX4_FENCE = {0: "nothing", 1: "warning only", 2: "hold", 3: "return", 4: "terminate", 5: "land"}
_PX4_BATT = {0: "warning only", 2: "land", 3: "return, land when critical"}


@dataclass(frozen=True, kw_only=True)
class FailsafeReport:
    """One vehicle's answer: what GCS loss does (`gcs_loss`), the whole `line`, and whether to warn."""

    vehicle: str
    gcs_loss: str
    line: str
    warning: bool
    params: dict[str, float | None]


def _action(table: Mapping[int, str | None], value: float | None, name: str) -> str:
    if value is None:
        return f"unknown (no {name} on board)"
    act = table.get(int(value), f"{name} {value:g}")
    return act if act is not None else f"nothing ({name} {value:g})"


def _seconds(value: float | None, default: str) -> str:
    return f" after {value:g} s" if value is not None else default


def report(vehicle: str, firmware: str, kind: str, params: Mapping[str, float | None]) -> FailsafeReport:
    """The report of one vehicle of `firmware` ("ArduPilot", "PX4") and `kind` ("copter", "rover")."""
    get = params.get
    parts: list[str]
    if firmware == "PX4":
        loss = _action(_PX4_LOSS, get("NAV_DLL_ACT"), "NAV_DLL_ACT")
        if get("NAV_DLL_ACT") is not None and _PX4_LOSS.get(int(get("NAV_DLL_ACT") or 0)) is not None:
            loss += _seconds(get("COM_DL_LOSS_T"), "")
        parts = [
            f"RC loss → {_action(_PX4_LOSS, get('NAV_RCL_ACT'), 'NAV_RCL_ACT')}",
            f"fence → {_action(_PX4_FENCE, get('GF_ACTION'), 'GF_ACTION')}",
            f"low battery → {_action(_PX4_BATT, get('COM_LOW_BAT_ACT'), 'COM_LOW_BAT_ACT')}",
        ]
    else:
        rover = kind == "rover"
        enable = get("FS_GCS_ENABLE")
        if rover and enable:
            loss = _action(_ROVER_ACTION, get("FS_ACTION"), "FS_ACTION")
        elif rover:
            loss = _action({0: None}, enable, "FS_GCS_ENABLE")
        else:
            loss = _action(_COPTER_GCS, enable, "FS_GCS_ENABLE")
        if enable:
            loss += _seconds(get("FS_GCS_TIMEOUT"), "")
        fence = get("FENCE_ENABLE")
        fence_text = (
            _action(_ROVER_FENCE if rover else _COPTER_FENCE, get("FENCE_ACTION"), "FENCE_ACTION")
            if fence
            else _action({0: None}, fence, "FENCE_ENABLE")
        )
        parts = [] if rover else [f"RC loss → {_action(_COPTER_THR, get('FS_THR_ENABLE'), 'FS_THR_ENABLE')}"]
        parts += [
            f"fence → {fence_text}",
            f"low battery → {_action(_ROVER_BATT if rover else _COPTER_BATT, get('BATT_FS_LOW_ACT'), 'BATT_FS_LOW_ACT')}",
        ]
        if not rover and get("RTL_ALT") is not None:
            parts.append(f"RTL at {float(get('RTL_ALT') or 0) / 100:g} m")
    warning = loss.startswith(("nothing", "unknown"))
    line = f"{vehicle}: GCS loss → {loss}; " + "; ".join(parts)
    return FailsafeReport(vehicle=vehicle, gcs_loss=loss, line=line, warning=warning, params=dict(params))


def names(firmware: str, kind: str) -> tuple[str, ...]:
    """The parameters `report` reads for a vehicle of `firmware` and `kind`."""
    return PX4 if firmware == "PX4" else ARDUROVER if kind == "rover" else ARDUPILOT
