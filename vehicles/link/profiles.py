"""Telemetry profiles: the message rates a link asks its vehicles for, the bytes per second that costs each
vehicle (from pymavlink's message lengths and the MAVLink 2 framing), and how many vehicles a link's
budget carries (a SiK radio: ~5.7 kB/s)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

_CRC = 2  # MAVLink 2: header (with its start byte), payload, CRC, and the signature when signed

# What a profile link turns off when a vehicle sends it unasked: periodic telemetry nothing in the GCS
# reads: what ArduRover and ArduCopter 4.7 SITL stream by default (their SRx_ groups, measured), and PX4's
# "normal" mode streams (src/modules/mavlink/mavlink_main.cpp, streams_mode_normal). Replies and events (acks,
# mission and parameter protocol, STATUSTEXT, camera messages, MISSION_ITEM_REACHED) are never turned off.
UNASKED = frozenset(
    getattr(mavlink, f"MAVLINK_MSG_ID_{name}")
    for name in (
        "ADSB_VEHICLE",
        "AHRS",
        "AHRS2",
        "AHRS3",
        "ALTITUDE",
        "ATTITUDE",
        "ATTITUDE_QUATERNION",
        "ATTITUDE_TARGET",
        "BATTERY_STATUS",
        "DEBUG",
        "DEBUG_FLOAT_ARRAY",
        "DEBUG_VECT",
        "DISTANCE_SENSOR",
        "EFI_STATUS",
        "EKF_STATUS_REPORT",
        "ESC_TELEMETRY_1_TO_4",
        "ESTIMATOR_STATUS",
        "EXTENDED_SYS_STATE",
        "FENCE_STATUS",
        "GIMBAL_DEVICE_ATTITUDE_STATUS",
        "GIMBAL_DEVICE_SET_ATTITUDE",
        "GIMBAL_MANAGER_SET_PITCHYAW",
        "GIMBAL_MANAGER_STATUS",
        "GLOBAL_POSITION_SENSOR",
        "GPS2_RAW",
        "GPS_STATUS",
        "HIGHRES_IMU",
        "HWSTATUS",
        "HYGROMETER_SENSOR",
        "LOCAL_POSITION_NED",
        "MCU_STATUS",
        "MEMINFO",
        "MOUNT_ORIENTATION",
        "NAMED_VALUE_FLOAT",
        "NAV_CONTROLLER_OUTPUT",
        "OBSTACLE_DISTANCE",
        "ODOMETRY",
        "OPEN_DRONE_ID_ARM_STATUS",
        "OPEN_DRONE_ID_LOCATION",
        "OPEN_DRONE_ID_SYSTEM",
        "ORBIT_EXECUTION_STATUS",
        "PING",
        "POSITION_TARGET_GLOBAL_INT",
        "POSITION_TARGET_LOCAL_NED",
        "POWER_STATUS",
        "RANGEFINDER",
        "RAW_IMU",
        "RAW_RPM",
        "RC_CHANNELS",
        "RC_CHANNELS_RAW",
        "RC_CHANNELS_SCALED",
        "RPM",
        "SCALED_IMU",
        "SCALED_IMU2",
        "SCALED_IMU3",
        "SCALED_PRESSURE",
        "SCALED_PRESSURE2",
        "SCALED_PRESSURE3",
        "SENSOR_OFFSETS",
        "SERVO_OUTPUT_RAW",
        "SIMSTATE",
        "SYSTEM_TIME",
        "TERRAIN_REPORT",
        "UTM_GLOBAL_POSITION",
        "VFR_HUD",
        "VIBRATION",
        "WIND",
        "WIND_COV",
    )
)

# What a vehicle sends that no message interval stops, and which every profile counts: its texts, the
# parameters it changes itself and its time-sync requests, at the rates ArduRover 4.7 SITL sends them on
# the ground (STATUSTEXT 0.7-0.95 Hz, PARAM_VALUE 0.25 Hz, TIMESYNC 0.1 Hz; tests/sitl/test_budget_ardupilot.py).
UNSTOPPABLE: Mapping[int, float] = {
    mavlink.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    mavlink.MAVLINK_MSG_ID_STATUSTEXT: 1.0,
    mavlink.MAVLINK_MSG_ID_PARAM_VALUE: 0.25,
    mavlink.MAVLINK_MSG_ID_TIMESYNC: 0.1,
}

_G = mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT
_S = mavlink.MAVLINK_MSG_ID_SYS_STATUS
_M = mavlink.MAVLINK_MSG_ID_MISSION_CURRENT
_R = mavlink.MAVLINK_MSG_ID_GPS_RAW_INT
_H = mavlink.MAVLINK_MSG_ID_HOME_POSITION


@dataclass(frozen=True, kw_only=True)
class TelemetryProfile:
    """A link's telemetry: the rates asked for (None: the firmware's own, today's), the bytes/s the link
    carries for all its vehicles (None: no budget), and whether unasked streams are turned off."""

    name: str
    rates: Mapping[int, float] | None
    budget: float | None
    quiet: bool
    about: str

    def streams(self, firmware_streams: Mapping[int, float]) -> Mapping[int, float]:
        """msgid -> Hz this profile asks a vehicle for (`firmware_streams`: what the monitor needs)."""
        return firmware_streams if self.rates is None else self.rates

    def vehicle_bytes(self, firmware_streams: Mapping[int, float], *, signed: bool = False) -> float:
        """Bytes per second one vehicle sends on this profile, at most: the streams asked for and UNSTOPPABLE."""
        rates = {**UNSTOPPABLE, **self.streams(firmware_streams)}
        return sum(hz * frame_bytes(m, signed=signed) for m, hz in rates.items())

    def fits(self, firmware_streams: Mapping[int, float], *, signed: bool = False) -> int | None:
        """How many vehicles the budget carries (None: no budget)."""
        if self.budget is None:
            return None
        return math.floor(self.budget / self.vehicle_bytes(firmware_streams, signed=signed))


def frame_bytes(msgid: int, *, signed: bool = False) -> int:
    """The most bytes a MAVLink 2 frame of `msgid` takes (its full payload: MAVLink 2 trims trailing zeros)."""
    payload = mavlink.mavlink_map[msgid].unpacker.size
    return mavlink.HEADER_LEN_V2 + payload + _CRC + (mavlink.MAVLINK_SIGNATURE_BLOCK_LEN if signed else 0)


SIK_BYTES = 5700.0  # a SiK radio's useful throughput at its default 64 kbit/s air rate, both ways shared

PROFILES: Mapping[str, TelemetryProfile] = {
    p.name: p
    for p in (
        TelemetryProfile(
            name="lan",
            rates=None,
            budget=None,
            quiet=False,
            about="today's rates (position 4 Hz), the firmware's own streams left on: a LAN or SITL",
        ),
        TelemetryProfile(
            name="sik",
            rates={_G: 2.0, _S: 0.5, _M: 1.0, _R: 0.5, _H: 0.1},
            budget=SIK_BYTES,
            quiet=True,
            about="a SiK radio (~5.7 kB/s shared by the link's vehicles): position 2 Hz, unasked streams off",
        ),
        TelemetryProfile(
            name="low",
            rates={_G: 1.0, _S: 0.2, _M: 0.5, _R: 0.2, _H: 0.1},
            budget=1000.0,
            quiet=True,
            about="a slow radio (~1 kB/s): position 1 Hz, unasked streams off",
        ),
    )
}
DEFAULT_PROFILE = "lan"


class UnknownProfile(ValueError):
    """A telemetry profile name that is not one of PROFILES."""


def telemetry_profile(name: str | TelemetryProfile | None) -> TelemetryProfile:
    """The profile called `name` (None: the default); raises UnknownProfile naming the ones there are."""
    if isinstance(name, TelemetryProfile):
        return name
    found = PROFILES.get(DEFAULT_PROFILE if name is None else name)
    if found is None:
        raise UnknownProfile(f"unknown telemetry profile {name!r}: expected one of {', '.join(PROFILES)}")
    return found


@dataclass(frozen=True, kw_only=True)
class Budget:
    """What a link's fleet costs on its profile: bytes/s per vehicle and in all, and how many fit."""

    profile: TelemetryProfile
    vehicles: int
    per_vehicle: float
    fits: int | None

    @property
    def total(self) -> float:
        return self.vehicles * self.per_vehicle

    @property
    def over(self) -> bool:
        return self.fits is not None and self.vehicles > self.fits

    def warning(self, url: str) -> str | None:
        """The operator's warning when the fleet on `url` exceeds the budget, else None."""
        if not self.over:
            return None
        return (
            f"link {url}: {self.vehicles} vehicles need {self.total:.0f} B/s of telemetry on profile "
            f"{self.profile.name!r}, which carries {self.profile.budget:.0f} B/s ({self.fits} vehicles at "
            f"{self.per_vehicle:.0f} B/s each)"
        )


def budget(
    profile: TelemetryProfile, vehicles: int, firmware_streams: Mapping[int, float], *, signed: bool = False
) -> Budget:
    """The `Budget` of `vehicles` vehicles on `profile`."""
    return Budget(
        profile=profile,
        vehicles=vehicles,
        per_vehicle=profile.vehicle_bytes(firmware_streams, signed=signed),
        fits=profile.fits(firmware_streams, signed=signed),
    )
