"""The console's mission run: one Runner at a time, a job on the console's loop, from the upload (where it
waits with its plan on board) through the start to its end. Every move of the stage is made here (`_enter`)."""

from __future__ import annotations

import asyncio
from collections.abc import Awaitable, Callable
from dataclasses import replace
from typing import Any

from gcs.console.jobs import Job, Jobs
from gcs.console.live.fleet_links import FleetLinks
from gcs.console.live.stage import Stage
from gcs.console.model import ActionUnavailable, ConsoleActionError, ConsoleState, UploadProgress
from gcs.console.state_store import StateStore
from gcs.execution.records import Record
from gcs.execution.runner import RunConfig, Runner
from gcs.fleetplan import FleetPlan, fence_and_rally
from missions.errors import ElaiaError

# the stage's moves: upload (idle/on board/finished -> uploading), on board, start, the run's end, forget
MOVES: dict[Stage, frozenset[Stage]] = {
    Stage.IDLE: frozenset({Stage.UPLOADING}),
    Stage.UPLOADING: frozenset({Stage.ON_BOARD, Stage.IDLE}),
    Stage.ON_BOARD: frozenset({Stage.RUNNING, Stage.UPLOADING, Stage.IDLE, Stage.FINISHED}),
    Stage.RUNNING: frozenset({Stage.FINISHED, Stage.IDLE}),
    Stage.FINISHED: frozenset({Stage.UPLOADING, Stage.IDLE}),
}


class MissionRun:
    """Owns the current Runner, its job, the start gate and the stage; the Runner's ports come from outside."""

    def __init__(
        self,
        store: StateStore,
        links: FleetLinks,
        jobs: Jobs,
        config: RunConfig,
        mission_path: str,
        *,
        emit: Callable[[Record], None],
        decide: Callable[[dict[str, Any]], Awaitable[bool]],
        forget_answers: Callable[[], None],
    ) -> None:
        self.store, self.links, self.jobs, self.config = store, links, jobs, config
        self.mission_path = mission_path
        self.emit, self.decide, self.forget_answers = emit, decide, forget_answers
        self._stage = Stage.IDLE
        self._runner: Runner | None = None
        self._job: Job | None = None
        self._go = asyncio.Event()  # set by start: the runner's before_start gate opens
        self._status: str | None = None  # how the current run ended
        self._error: ElaiaError | None = None

    @property
    def stage(self) -> Stage:
        return self._stage

    @property
    def runner(self) -> Runner | None:
        return self._runner

    def _enter(self, stage: Stage) -> None:
        """The one place the stage moves."""
        if stage == self._stage:
            return
        if stage not in MOVES[self._stage]:
            raise RuntimeError(f"the console's run cannot go from {self._stage} to {stage}")
        self._stage = stage

    def active(self) -> Runner | None:
        """The runner while its run() is under way (it then commands the vehicles), else None."""
        return self._runner if self._job is not None and not self._job.done() else None

    def live_runner(self) -> Runner:
        runner = self._runner
        if self._stage != Stage.RUNNING or runner is None or runner.snapshot() is None:
            raise ActionUnavailable("no mission is running (s starts one)")
        return runner

    def not_running(self, what: str) -> None:
        if self._stage == Stage.RUNNING:
            raise ConsoleActionError(f"the mission is running: {what}")
        if self._stage == Stage.UPLOADING:
            raise ConsoleActionError("an upload is under way; wait for it to finish")

    # -- upload, start ---------------------------------------------------------------------------------

    async def upload(self) -> None:
        """A Runner for the plan shown: returns once the plan is on board, where it waits for `start`."""
        self.not_running("its vehicles get new items from repairs and replans (n)")
        fleet = _fleet(self.store.state)
        await self.links.ready()
        self.store.update(
            lambda s: replace(s, uploads={}, activity="upload: waiting for every vehicle, preparing contingencies…")
        )
        try:
            await self._on_board(fleet)
        finally:
            self.store.update(lambda s: replace(s, activity=None))
        self.store.log("upload", "every vehicle has its items on board; press s to start")

    async def _on_board(self, fleet: FleetPlan) -> None:
        await self.drop()
        on_board = asyncio.get_running_loop().create_future()
        go = self._go = asyncio.Event()

        async def gate() -> None:
            if not on_board.done():
                on_board.set_result(None)
            await go.wait()

        runner = Runner(
            fleet.mission,
            fleet,
            self.config,
            emit=self.emit,
            mission_path=self.mission_path,
            approve=self.decide,
            links=self.links.links,
            upload_progress=self._upload_progress,
            before_start=gate,
        )
        self._runner, self._status, self._error = runner, None, None
        self._enter(Stage.UPLOADING)
        job = self._job = self.jobs.spawn(self._execute(runner), "run")
        ended = asyncio.ensure_future(job.wait())
        try:
            await asyncio.wait({on_board, ended}, return_when=asyncio.FIRST_COMPLETED)
        finally:
            ended.cancel()
        if not on_board.done():
            on_board.cancel()
            self._enter(Stage.IDLE)
            raise ConsoleActionError(f"upload stopped: {self._error or 'cancelled'}")
        failed = {v: up.failed for v, up in self.store.state.uploads.items() if up.failed}
        if failed:
            await self.drop()
            self._enter(Stage.IDLE)
            raise ConsoleActionError(
                "upload failed for "
                + "; ".join(f"{v}: {e}" for v, e in sorted(failed.items()))
                + " — press u to try again"
            )
        self._enter(Stage.ON_BOARD)

    def _upload_progress(self, vehicle: str, done: int, total: int) -> None:
        self.store.update(lambda s: replace(s, uploads={**s.uploads, vehicle: UploadProgress(done=done, total=total)}))

    async def start(self) -> None:
        if self._stage == Stage.RUNNING:
            raise ConsoleActionError("the mission is already running")
        if self._stage != Stage.ON_BOARD:
            await self.upload()
        self._enter(Stage.RUNNING)
        self.store.log("start", "starting every vehicle (copters take off); the clock starts once all are ready")
        self._go.set()

    # -- the run -----------------------------------------------------------------------------------------

    async def _execute(self, runner: Runner) -> None:
        """The job's body: the run to its end; how it ended is kept and said in the log."""
        try:
            status = await runner.run()
        except ElaiaError as e:
            self._status, self._error = "failed", e
            text = f"{e.title}: {e}"
            self.store.update(lambda s: replace(s, activity=None).log("run", text, "error"))
            self._ended(runner, Stage.FINISHED if runner.live else Stage.IDLE)
            return
        except asyncio.CancelledError:  # dropped: whoever dropped it moves the stage
            raise
        except Exception:
            self._ended(runner, Stage.FINISHED if runner.live else Stage.IDLE)
            raise  # a fault of the GCS's own: the job says it in the log
        self._status = status
        self._ended(runner, Stage.FINISHED)
        self.store.log("run", f"mission {status}", "info" if status == "complete" else "error")

    def _ended(self, runner: Runner, stage: Stage) -> None:
        if self._runner is runner:
            self._enter(stage)

    async def replan(self) -> None:
        """Re-plan what is left of the running mission (the runner solves it and uploads what changed)."""
        if not await self.live_runner().replan():
            raise ConsoleActionError("a repair is under way (or nothing is left to re-plan); try again after it")

    async def drop(self) -> None:
        """Cancel the current run (one not started, or on quit) and wait until it has let go of the links."""
        job, self._job = self._job, None
        if job is not None:
            await self.jobs.stop(job)
        self.forget_answers()

    async def forget(self) -> None:
        """A plan on board or a run ended: dropped, and what it showed cleared (before a new plan)."""
        if self._stage in (Stage.ON_BOARD, Stage.FINISHED):
            await self.drop()
            self._runner = None
            self._enter(Stage.IDLE)
            self.store.update(
                lambda s: replace(
                    s,
                    uploads={},
                    proposals=(),
                    late_tasks=frozenset(),
                    done_tasks=frozenset(),
                    blocked=(),
                    now=None,
                    current_item={},
                )
            )

    async def wait_finished(self, timeout: float | None = None) -> str:
        """The status the run ended with (complete, aborted, failed); for scripts and `gcs demo --headless`."""
        job = self._job
        if job is None:
            raise ConsoleActionError("no mission has been started")
        await asyncio.wait_for(job.wait(), timeout)
        return self._status or "cancelled"


def _fleet(s: ConsoleState) -> FleetPlan:
    if s.schedule is None:
        raise ConsoleActionError("nothing to upload yet: plan first (p)")
    if s.net is None or not s.items:
        raise ConsoleActionError("this plan has no items for the vehicles (see the plan's warning); replan (n)")
    return FleetPlan(
        mission=s.mission, schedule=s.schedule, net=s.net, items=dict(s.items), **fence_and_rally(s.mission)
    )
