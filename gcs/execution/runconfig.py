"""How a run is configured, its error, and the approval protocol."""

from __future__ import annotations

from collections.abc import Awaitable
from dataclasses import dataclass, field
from typing import Any, Protocol

from gcs.execution.controller import ControlConfig
from missions.errors import ElaiaError
from missions.planner import PlannerConfig
from missions.repair import RepairPolicy
from vehicles.link import ProtocolTimeouts, SigningKey


@dataclass(frozen=True, kw_only=True)
class RunConfig:
    time_scale: float = 1.0
    control: ControlConfig = field(default_factory=ControlConfig)
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    wait: float = 15.0  # seconds for every vehicle's first heartbeat
    ready: float = 120.0  # wall seconds every vehicle gets to have a position estimate before any is started
    timeouts: ProtocolTimeouts | None = None
    tlog_dir: str | None = None
    max_seconds: float | None = None  # wall seconds before the run aborts everyone
    verify: bool = True  # read every upload back
    repair_policy: RepairPolicy = field(default_factory=RepairPolicy)
    signing_key: SigningKey | None = None  # MAVLink 2 signing on every link (one stream table for all)
    signing_times: str | None = None  # the file the signing timestamps are kept in across restarts
    outs: tuple[str, ...] = ()  # --out URLs: other ground stations every vehicle's traffic is forwarded to


class RunError(ElaiaError):
    title = "run"


class Approver(Protocol):
    """Asked before a repair is adopted (`gcs run --approve`: a line on stdin; the console: the a/x keys):
    True adopts it, False rejects it (the halted vehicles keep holding), "abort" rejects it and aborts them."""

    def __call__(self, request: dict[str, Any], /) -> bool | str | Awaitable[bool | str]: ...
