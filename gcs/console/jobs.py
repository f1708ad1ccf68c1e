"""Long-running work of the console (the run, the links, the telemetry), each a Job on the one event loop.

The app starts them as Textual workers (`ConsoleApp` passes its `run_worker`); without an app
(`gcs demo --headless`) they are plain asyncio tasks. A job records its own outcome: `wait` only waits,
and cancelling the one who waits leaves the job running."""

from __future__ import annotations

import asyncio
from collections.abc import Callable, Coroutine
from typing import Any, Protocol


class Cancellable(Protocol):
    """What starting a coroutine returns: a Textual Worker or an asyncio Task."""

    def cancel(self) -> Any: ...


Failed = Callable[[str, Exception], None]  # (job name, its error): an error no job handled itself
Start = Callable[[Coroutine[Any, Any, Any], str], Cancellable]  # (coroutine, name) -> its worker or task


def start_task(coro: Coroutine[Any, Any, Any], name: str) -> Cancellable:
    return asyncio.get_running_loop().create_task(coro, name=name)


class Job:
    """One coroutine under way: `cancel`, `done`, `wait` (never raises the job's error)."""

    def __init__(self, coro: Coroutine[Any, Any, Any], name: str, start: Start, failed: Failed) -> None:
        self.name = name
        self._failed = failed
        self._coro = coro
        self._started = False
        self._ended = asyncio.Event()
        self._handle = start(self._body(), name)

    async def _body(self) -> None:
        self._started = True
        try:
            await self._coro
        except Exception as e:  # a fault of the GCS's own: said where the operator looks,
            # while the keys stay live (the safety keys reach the vehicles over the links without a run)
            self._failed(self.name, e)
        finally:
            self._ended.set()

    def cancel(self) -> None:
        self._handle.cancel()
        if not self._started:  # cancelled before its first step: its body never runs to say it ended
            self._coro.close()
            self._ended.set()

    def done(self) -> bool:
        return self._ended.is_set()

    async def wait(self) -> None:
        await self._ended.wait()


class Jobs:
    """The jobs a backend has under way; `stop` cancels them all and waits for each to end."""

    def __init__(self, failed: Failed) -> None:
        self._failed = failed
        self._start: Start = start_task
        self._jobs: list[Job] = []

    def use(self, start: Start) -> None:
        self._start = start

    def spawn(self, coro: Coroutine[Any, Any, Any], name: str) -> Job:
        self._jobs = [j for j in self._jobs if not j.done()]
        job = Job(coro, name, self._start, self._failed)
        self._jobs.append(job)
        return job

    async def stop(self, job: Job | None = None) -> None:
        """Cancel `job` (None: every job) and wait until it has let go of what it held."""
        jobs = [job] if job is not None else list(self._jobs)
        for j in jobs:
            j.cancel()
        for j in jobs:
            await j.wait()
