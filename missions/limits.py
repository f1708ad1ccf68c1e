"""The bounds a mission file must keep, with their units: what the loader refuses, and why there.

Each bound is far above any real mission and far below what breaks the pipeline further on:
CP-SAT works in 64-bit integers (times are milliseconds, objective terms are scaled by 10^6), the
GCS turns east/north metres into latitude/longitude on a flat earth around `origin`, and MAVLink
carries params as 32-bit floats. A value past a bound is refused with the bound and its unit in the
message, so an operator never meets an OR-Tools `TypeError` or a plan that cannot be flown.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, kw_only=True)
class Limits:
    # --- the file and its YAML ----------------------------------------------------------------
    file_bytes: int = 16 * 1024 * 1024  # a 400,000-point map is 10 MB
    depth: int = 20  # nesting levels; a mission file needs 7 (tasks.t.recipes[0].needs.s)
    nodes: int = 3_000_000  # YAML values in the file (400,000 points are 1.6 million)
    alias_nodes: int = 10_000  # values that aliases (*name) may add, all uses together: no anchor bombs
    # --- counts -------------------------------------------------------------------------------
    points: int = 500_000
    roads: int = 1_000_000
    vehicles: int = 1_000
    tasks: int = 5_000
    recipes: int = 100  # per task
    goals: int = 10_000
    events: int = 1_000
    # --- numbers, with their units -------------------------------------------------------------
    seconds: float = 7 * 86_400.0  # any duration, window bound or latency: one week
    offset_m: float = 100_000.0  # a point's east/north from origin: the flat-earth frame holds to ~0.1 %
    road_m: float = 1_000_000.0  # a road's length
    speed_min: float = 0.1  # m/s: slower, and a 100 km leg takes 12 days
    speed_max: float = 100.0  # m/s (360 km/h)
    altitude_max: float = 10_000.0  # m above home (ArduPilot refuses 83 km; airspace ends well before)
    origin_alt: tuple[float, float] = (-1_000.0, 10_000.0)  # m above mean sea level
    units: int = 1_000  # service units a vehicle offers or a recipe needs, a colour's capacity
    weight: float = 1_000.0  # objective factors
    amount: float = 1_000_000.0  # a recipe's reward and cost
    consumable: float = 1_000_000_000.0  # a vehicle's stock of a consumable, a recipe's use of it
    param: float = 3.4e38  # a MAVLink command param is a 32-bit float


LIMITS = Limits()
