"""Waiting on what a link hears: a vehicle's heartbeat, its leaving BOOT, any condition; and what a call to a
vehicle needs, its firmware and its target component (`link.vehicles`)."""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Callable, Iterable

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from vehicles.firmware import GENERIC, Firmware
from vehicles.link.errors import VehicleNotFound
from vehicles.link.protocol import Target
from vehicles.link.registry import Registry, VehicleState
from vehicles.link.signing import SigningState
from vehicles.link.signing_report import signing_problem


class Vehicles:
    """The vehicles of a link, as its callers wait for them. Its ports: the `registry` (what the link has
    heard), the `clock`, the link's `url` for messages, the `signing` state that explains a silent vehicle.
    The link calls `changed()` whenever the registry does."""

    def __init__(
        self,
        *,
        registry: Registry,
        clock: Callable[[], float],
        url: Callable[[], str],
        signing: SigningState,
        strangers: Callable[[], Iterable[int]] = tuple,
    ) -> None:
        """`strangers`: the sysids heard that the link does not serve (named when the one waited for is not)."""
        self.registry = registry
        self._clock, self._url, self._signing, self._strangers = clock, url, signing, strangers
        self._changed = asyncio.Event()

    def changed(self) -> None:
        """Wake every wait: the registry changed."""
        self._changed.set()

    def firmware(self, sysid: int) -> Firmware:
        """The firmware of a vehicle, from its heartbeat (the spec's generic one before it is heard)."""
        state = self.registry.get(sysid)
        return state.firmware if state is not None else GENERIC

    def target(self, sysid: int) -> Target:
        """The autopilot component of a vehicle that has sent a heartbeat; VehicleNotFound otherwise."""
        state = self.registry.get(sysid)
        if state is None:
            raise VehicleNotFound(f"no heartbeat from vehicle {sysid} on {self._url()}", origin="target", sysid=sysid)
        return Target(system=sysid, component=state.compid)

    async def wait_until(self, pred: Callable[[], bool], timeout: float) -> bool:
        """Wait, on what the link hears, until `pred()` holds; False after `timeout` seconds of the link's clock."""
        deadline = self._clock() + timeout
        while not pred():
            left = deadline - self._clock()
            if left <= 0:
                return False
            self._changed.clear()
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._changed.wait(), left)
        return True

    async def wait(self, sysid: int, timeout: float = 10.0) -> VehicleState:
        """Wait for a vehicle's heartbeat; VehicleNotFound (or why signing keeps it from us) after `timeout`."""
        if not await self.wait_until(lambda: self.registry.get(sysid) is not None, timeout):
            problem = signing_problem(self._signing, sysid)
            if problem is not None:
                raise type(problem)(
                    f"{problem}; nothing else heard from it on {self._url()} within {timeout:g} s",
                    origin="wait_vehicle",
                    sysid=sysid,
                )
            others = [v.sysid for v in self.registry.vehicles() if v.mav_type != mavlink.MAV_TYPE_GCS]
            others = sorted({*others, *self._strangers()})
            heard = (
                f"; vehicle{'s' if len(others) > 1 else ''} {', '.join(map(str, others))} "
                f"heartbeat{'' if len(others) > 1 else 's'} on this link: is sysid {sysid} right?"
                if others
                else ""
            )
            raise VehicleNotFound(
                f"no heartbeat from vehicle {sysid} on {self._url()} within {timeout:g} s{heard}",
                origin="wait_vehicle",
                sysid=sysid,
            )
        return self.registry.known(sysid)

    async def wait_ready(self, sysid: int, timeout: float = 30.0) -> VehicleState:
        """Wait for a vehicle's heartbeat and for it to leave BOOT/CALIBRATING (VehicleNotFound after `timeout`)."""
        deadline = self._clock() + timeout
        state = await self.wait(sysid, timeout)
        if not await self.wait_until(lambda: not self.registry.known(sysid).booting, deadline - self._clock()):
            raise VehicleNotFound(
                f"vehicle {sysid} on {self._url()} still booting after {timeout:g} s "
                f"(system_status {self.registry.known(sysid).system_status})",
                origin="wait_ready",
                sysid=sysid,
            )
        return self.registry.get(sysid) or state
