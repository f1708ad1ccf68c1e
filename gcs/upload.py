"""Upload every vehicle's items at once, grouped by link, verify by download; one result per vehicle."""

from __future__ import annotations

import asyncio
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

from gcs.failsafe import FailsafeReport
from gcs.links import tlog_path
from gcs.preflight import failsafes
from missions.model import Mission
from vehicles.firmware import differences, stated_mismatch
from vehicles.items import MissionItem
from vehicles.link import (
    LinkError,
    MissionRejected,
    ProtocolTimeouts,
    SigningKey,
    SigningState,
    open_link,
)


@dataclass(frozen=True, kw_only=True)
class UploadResult:
    vehicle: str
    sysid: int
    link: str
    items: int
    seconds: float | None = None
    verified: bool = False
    error: str | None = None  # the operator's words, e.g. "vehicle stopped answering: …"
    fence: int = 0  # geofence items uploaded and verified with the mission (mission type 1)
    rally: int = 0  # rally points (mission type 2)
    failsafe: FailsafeReport | None = None  # what it will do if this GCS is lost (read once it holds its mission)

    @property
    def ok(self) -> bool:
        return self.error is None and self.verified


ProgressFn = Callable[[str, str, int, int], None]  # vehicle, phase (wait/upload/verify), done, total


async def upload_fleet(
    mission: Mission,
    items: Mapping[str, Sequence[MissionItem]],
    *,
    vehicles: Sequence[str] | None = None,
    wait: float = 10.0,
    timeouts: ProtocolTimeouts | None = None,
    signing_key: SigningKey | None = None,
    tlog_dir: str | None = None,
    progress: ProgressFn | None = None,
    fence: Mapping[str, Sequence[MissionItem]] | None = None,
    rally: Mapping[str, Sequence[MissionItem]] | None = None,
) -> list[UploadResult]:
    """Upload to the named vehicles (default all) concurrently, each one's geofence and rally points after
    its mission (each verified by download); a failure never stops the others."""
    extra = {n: (tuple((fence or {}).get(n, ())), tuple((rally or {}).get(n, ()))) for n in items}
    names = list(vehicles) if vehicles is not None else list(items)
    by_link: dict[str, list[str]] = {}
    for name in names:
        by_link.setdefault(mission.vehicles[name].link, []).append(name)
    signing = SigningState(signing_key) if signing_key is not None else None  # one stream table, every link
    groups = [
        _upload_link(
            url,
            group,
            mission,
            items,
            extra,
            wait=wait,
            timeouts=timeouts,
            signing=signing,
            tlog_dir=tlog_dir,
            progress=progress,
        )
        for url, group in by_link.items()
    ]
    results = [r for rs in await asyncio.gather(*groups) for r in rs]
    order = {n: i for i, n in enumerate(names)}
    return sorted(results, key=lambda r: order[r.vehicle])


Extra = Mapping[str, tuple[tuple[MissionItem, ...], tuple[MissionItem, ...]]]  # vehicle -> (fence, rally)


async def _upload_link(
    url: str,
    names: list[str],
    mission: Mission,
    items: Mapping[str, Sequence[MissionItem]],
    extra: Extra,
    *,
    wait: float,
    timeouts: ProtocolTimeouts | None,
    signing: SigningState | None,
    tlog_dir: str | None,
    progress: ProgressFn | None,
) -> list[UploadResult]:
    tlog = tlog_path(tlog_dir, url)
    opened = time.monotonic()
    try:
        # a tcp vehicle not booted yet is not listening: keep connecting for the whole --wait
        serve = {mission.vehicles[n].sysid for n in names}  # another sysid heard is named, never served
        async with open_link(
            url,
            timeouts=timeouts,
            signing=signing,
            tlog=tlog,
            connect_wait=wait,
            serve=serve,
            profile=mission.telemetry.get(url),
        ) as link:
            # what is left of it for the heartbeats, and at least one and a half heartbeat periods after connecting
            wait = max(1.5, round(wait - (time.monotonic() - opened), 1))
            return list(
                await asyncio.gather(
                    *(
                        _upload_one(
                            link,
                            name,
                            mission.vehicles[name].sysid,
                            url,
                            items[name],
                            extra[name],
                            wait,
                            progress,
                            mission.vehicles[name].firmware,
                            mission.vehicles[name].kind,
                        )
                        for name in names
                    )
                )
            )
    except LinkError as e:
        return [
            UploadResult(
                vehicle=n, sysid=mission.vehicles[n].sysid, link=url, items=len(items[n]), error=f"{e.title}: {e}"
            )
            for n in names
        ]


async def _upload_one(
    link,
    name: str,
    sysid: int,
    url: str,
    items: Sequence[MissionItem],
    extra: tuple[tuple[MissionItem, ...], tuple[MissionItem, ...]],
    wait: float,
    progress: ProgressFn | None,
    firmware: str | None = None,
    kind: str = "copter",
) -> UploadResult:
    def report(phase: str):
        return (lambda ev: progress(name, phase, ev.done, ev.total)) if progress else None

    started = time.perf_counter()
    stage = ""  # "fence" or "rally" once the mission is on board and verified
    try:
        if progress:
            progress(name, "wait", 0, len(items))
        state = await link.vehicles.wait(sysid, timeout=wait)
        wrong = stated_mismatch(firmware, state.autopilot)
        if wrong is not None:
            return UploadResult(vehicle=name, sysid=sysid, link=url, items=len(items), error=f"firmware: {wrong}")
        await link.mission.upload(sysid, items, progress=report("upload"))
        await link.mission.verify(sysid, items, progress=report("verify"))
        for what, more in zip(("fence", "rally"), extra, strict=True):
            if more:
                stage = what
                await link.mission.upload(sysid, more, progress=report(what), mission_type=more[0].mission_type)
                await link.mission.verify(sysid, more)
        stage = ""
        checked = await failsafes(link, sysid, name, kind)  # the pre-flight check, where the fences are
    except LinkError as e:
        error = f"{e.title}: {e}"
        if stage:
            error = f"{stage}: {error}"
        if isinstance(e, MissionRejected) and not stage:
            error += await _left_after_refusal(link, sysid, items)
        return UploadResult(
            vehicle=name,
            sysid=sysid,
            link=url,
            items=len(items),
            seconds=time.perf_counter() - started,
            error=error + _conflict(link, sysid, "; "),
        )
    # Another address speaking as this vehicle: what was verified is the bound address's mission, and which
    # of the two is the vehicle the operator must say (before the first heartbeat, anyone could be first).
    return UploadResult(
        vehicle=name,
        sysid=sysid,
        link=url,
        items=len(items),
        seconds=time.perf_counter() - started,
        verified=True,
        error=_conflict(link, sysid, "") or None,
        fence=len(extra[0]),
        rally=len(extra[1]),
        failsafe=checked,
    )


def _conflict(link, sysid: int, sep: str) -> str:
    conflict = next((c for c in link.peers.conflicts() if c.sysid == sysid), None)
    return "" if conflict is None else f"{sep}address conflict: {conflict.describe()}"


async def _left_after_refusal(link, sysid: int, items: Sequence[MissionItem]) -> str:
    """What a vehicle holds after refusing an upload, read back: ArduPilot keeps the items it took before the
    refused one, written over its previous mission, so it may now hold a mix of the two."""
    try:
        got = await link.mission.download(sysid)
    except LinkError:
        return ""
    if not got:
        return "; the vehicle now holds no mission"
    fw = link.vehicles.firmware(sysid)
    # home is not this mission's (ArduPilot keeps its own at 0, PX4 is not sent it); `got` is in plan numbers
    first = 1 if fw.home_at_item0 or fw.seq_offset else 0
    held = {it.seq: it for it in got}
    new = first
    while new < len(items) and new in held and not differences(fw, items[new], held[new]):
        new += 1
    span = f"item {first}" if new == first + 1 else f"items {first}-{new - 1}"
    parts = [f"{span} of this mission" if new > first else "none of this mission"]
    others = len(got) - (new - first) - (1 if fw.home_at_item0 else 0)
    if others > 0:
        parts.append(f"{others} other items after them")
    return f"; the vehicle now holds {len(got)} items: {', '.join(parts)} (do not fly it)"


class ProgressBars:
    """One progress bar per vehicle on a terminal (redrawn in place), or a line per phase otherwise."""

    def __init__(self, names: Sequence[str], stream=sys.stderr, width: int = 24) -> None:
        self.names, self.stream, self.width = list(names), stream, width
        self.state: dict[str, tuple[str, int, int]] = {n: ("wait", 0, 0) for n in names}
        self.tty = bool(getattr(stream, "isatty", lambda: False)())
        self.drawn = False
        self.last_phase: dict[str, str] = {}

    def __call__(self, vehicle: str, phase: str, done: int, total: int) -> None:
        self.state[vehicle] = (phase, done, total)
        if self.tty:
            self._draw()
        elif self.last_phase.get(vehicle) != phase:
            self.last_phase[vehicle] = phase
            print(f"  {vehicle}: {phase}…", file=self.stream, flush=True)

    def _draw(self) -> None:
        if self.drawn:
            self.stream.write(f"\x1b[{len(self.names)}F")
        for n in self.names:
            phase, done, total = self.state[n]
            frac = done / total if total else 0.0
            bar = "#" * int(frac * self.width)
            self.stream.write(f"\x1b[2K  {n:<10} {phase:<7} [{bar:<{self.width}}] {done}/{total}\n")
        self.stream.flush()
        self.drawn = True
