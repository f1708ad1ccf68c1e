"""The operations in flight on a link: each sans-IO operation run to its end, fed what its vehicle sends and
the ticks of the clock, its messages sent and its events published; its failure raised as a typed error."""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from typing import Any

from vehicles.link.errors import LinkClosed
from vehicles.link.events import OperationEvent, _raise_for
from vehicles.link.protocol import Done, Failed, Operation, Progress, Step
from vehicles.link.signing import SigningState
from vehicles.link.signing_report import refused_frames, signing_problem
from vehicles.link.subscribers import Subscribers

ProgressCallback = Callable[[Progress], None]
Send = Callable[[Any, int], None]  # (message, sysid): one message to one vehicle


class _Running:
    def __init__(self, sysid: int, op: Operation, future: asyncio.Future, progress: ProgressCallback | None):
        self.sysid, self.op, self.future, self.progress = sysid, op, future, progress


class Operations:
    """Runs operations on a link's vehicles; those under one lock (e.g. "mission") on one vehicle one at a time.

    Its ports: `send` a message to a vehicle, the `subscribers` told of progress and outcomes, the `clock`,
    `closed` (why no operation can start now, None while the link is open) and the `signing` state that
    explains a time-out when the vehicle's frames are refused."""

    def __init__(
        self,
        *,
        send: Send,
        subscribers: Subscribers,
        clock: Callable[[], float],
        closed: Callable[[], str | None],
        signing: SigningState,
    ) -> None:
        self._send, self._subscribers, self._clock, self._closed = send, subscribers, clock, closed
        self._signing = signing
        self._running: list[_Running] = []
        self._locks: dict[tuple[int, str], asyncio.Lock] = {}

    @property
    def running(self) -> bool:
        return bool(self._running)

    async def run(
        self, sysid: int, op: Operation, *, progress: ProgressCallback | None = None, lock: str = "mission"
    ) -> Any:
        """Run one operation to its end: its Done value, or its Failed raised as the matching LinkError."""
        async with self._locks.setdefault((sysid, lock), asyncio.Lock()):
            closed = self._closed()
            if closed is not None:
                raise LinkClosed(closed, origin=op.name, sysid=sysid)
            run = _Running(sysid, op, asyncio.get_running_loop().create_future(), progress)
            refused = refused_frames(self._signing, sysid)
            self._running.append(run)
            try:
                self._apply(run, op.start(self._clock()))
                result = await run.future
            finally:
                self._running.remove(run)
        if isinstance(result, Failed):
            if (
                result.kind == "timeout"
                and (problem := signing_problem(self._signing, sysid, since=refused)) is not None
            ):
                # "no MISSION_REQUEST" is what it looks like; signing is why: say so
                raise type(problem)(
                    f"{problem} ({result.message})", origin=result.op, sysid=sysid, result=result.result
                )
            _raise_for(result, sysid)
        return result

    def receive(self, sysid: int, msg: Any, now: float) -> None:
        """A message from vehicle `sysid`'s autopilot, to every operation on that vehicle."""
        for run in list(self._running):
            if run.sysid == sysid:
                self._apply(run, run.op.receive(msg, now))

    def tick(self, now: float) -> None:
        for run in list(self._running):
            self._apply(run, run.op.tick(now))

    def abort(self, message: str) -> None:
        """End every operation in flight with LinkClosed(`message`): the link is gone."""
        for run in list(self._running):
            if not run.future.done():
                run.future.set_exception(LinkClosed(message, origin=run.op.name, sysid=run.sysid))

    def _apply(self, run: _Running, step: Step) -> None:
        for msg in step.send:
            self._send(msg, run.sysid)
        for ev in step.events:
            if self._subscribers:
                self._subscribers.publish(OperationEvent(sysid=run.sysid, event=ev))
            if isinstance(ev, Progress) and run.progress is not None:
                run.progress(ev)
            elif isinstance(ev, Done) and not run.future.done():
                run.future.set_result(ev.value)
            elif isinstance(ev, Failed) and not run.future.done():
                run.future.set_result(ev)  # raised by run() as the matching LinkError
