"""What the console shows of a live fleet: the link registries and the runner's snapshot, read every
REFRESH_S (and after every record) into the ConsoleState, with the photos the links report in between."""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections.abc import Callable, Mapping
from dataclasses import replace
from typing import Any

from gcs.console.model import VehicleMessage, VehicleRow, vehicle_messages
from gcs.console.photos import PHOTO_FRAMES, photo_spot
from gcs.console.state_store import StateStore
from gcs.execution.runner import Runner
from missions.errors import ElaiaError
from vehicles.link import Link

REFRESH_S = 0.5  # the fleet table, items and marking are read this often (and after every record)


class Telemetry:
    """Reads the fleet into the store; owns which STATUSTEXTs of each link it has shown already and the photos
    heard since the last read."""

    def __init__(
        self,
        store: StateStore,
        links: Mapping[str, Link],
        runner: Callable[[], Runner | None],
        injected: Callable[[], tuple[str, ...]],
        time_scale: float,
    ) -> None:
        self.store, self.links, self.runner, self.injected = store, links, runner, injected
        self.time_scale = time_scale
        self._texts_seen: dict[str, int] = {}  # link URL -> the registry's STATUSTEXTs already shown
        self._photos: dict[str, list[tuple[float, float]]] = {}  # vehicle -> photos not yet in the state

    async def forever(self) -> None:
        # only the links of vehicles with a survey sensor are watched: a subscriber makes the link publish every
        # frame, and each one wakes the watcher on the loop the screen and the run share
        cameras = {v.link for v in self.store.state.mission.vehicles.values() if v.sensors}
        watchers = [asyncio.create_task(self.photos(url, link)) for url, link in self.links.items() if url in cameras]
        try:
            while True:
                self.refresh()
                await asyncio.sleep(REFRESH_S)
        finally:  # the job cancelled, or a read that failed (its error as before): the watchers go with it
            for w in watchers:
                w.cancel()

    async def photos(self, url: str, link: Link) -> None:
        """Keep the photos the link's vehicles report (CAMERA_FEEDBACK, CAMERA_TRIGGER) for the next read."""
        mission = self.store.state.mission
        names = {v.sysid: n for n, v in mission.vehicles.items() if v.link == url and v.sensors}
        async with contextlib.aclosing(link.events()) as stream:
            async for ev in stream:
                msg = getattr(ev, "msg", None)
                if msg is None or msg.get_type() not in PHOTO_FRAMES or ev.sysid not in names:
                    continue
                spot = photo_spot(msg, mission.origin, link.registry.get(ev.sysid))
                if spot is not None:
                    self._photos.setdefault(names[ev.sysid], []).append(spot)

    def refresh(self) -> None:
        """Read the link registries and the runner's snapshot."""
        mission = self.store.state.mission
        rows = []
        for name, v in mission.vehicles.items():
            link = self.links.get(v.link)
            st = link.registry.get(v.sysid) if link is not None else None
            if link is None or st is None:
                rows.append(replace(VehicleRow.planned(mission, name), link_up=None if link is None else True))
            else:
                up = link.transport is not None and not link.transport.closed
                rows.append(VehicleRow.from_state(mission, name, st, link_now=link.now(), link_up=up))
        runner = self.runner()
        heard = self._messages(runner)
        changes: dict[str, Any] = {"faults_injected": self.injected()}
        snap = runner.snapshot() if runner is not None else None
        if snap is not None:
            plan = snap.plan
            changes.update(current_item=dict(snap.current), done_tasks=snap.done, marking=snap.marking(), now=snap.now)
            if self.store.state.schedule is not plan.fleet.schedule:
                try:
                    team = plan.team
                except ElaiaError:
                    team = None
                changes.update(schedule=plan.fleet.schedule, net=plan.net, hierarchy=team, items=dict(plan.items))
        taken, self._photos = self._photos, {}
        self.store.update(lambda s: replace(s.with_vehicles(rows).heard(heard).with_photos(taken), **changes))

    def _messages(self, runner: Runner | None) -> list[VehicleMessage]:
        """The STATUSTEXTs heard since the last read: the messages pane and the log."""
        mission = self.store.state.mission
        heard: list[VehicleMessage] = []
        for url, link in self.links.items():
            texts = link.registry.texts(self._texts_seen.get(url, 0))
            if texts:
                self._texts_seen[url] = link.registry.texts_heard
                names = {v.sysid: n for n, v in mission.vehicles.items() if v.link == url}
                heard += vehicle_messages(
                    texts,
                    names,
                    link_now=link.now(),
                    wall_now=time.time(),
                    mission_now=runner.now() if runner is not None and runner.live else None,
                    time_scale=self.time_scale,
                )
        return heard
