"""The mission's keys: plan, upload, start (asks first), pause, resume, replan, and a fault for the demo."""

from __future__ import annotations

from collections.abc import Callable

from gcs.console.confirmations import start_question
from gcs.console.fault_screen import FaultScreen
from gcs.console.ports import Handlers, Ports, act_on


class MissionKeys:
    """Given the app's ports and the upload panel's reset and progress (the bars follow the upload)."""

    def __init__(
        self, ports: Ports, *, upload_reset: Callable[[], None], upload_progress: Callable[[str, int, int], None]
    ) -> None:
        self.ports = ports
        self.upload_reset, self.upload_progress = upload_reset, upload_progress

    def handlers(self) -> Handlers:
        b = self.ports.backend
        return {
            "plan": act_on(self.ports, "plan", b.plan),
            "replan": act_on(self.ports, "replan", b.replan),
            "upload": self.upload,
            "start": self.start,
            "pause": act_on(self.ports, "pause", b.pause),
            "resume": act_on(self.ports, "resume", b.resume),
            "fault": self.fault,
        }

    def upload(self) -> None:
        self.upload_reset()
        self.ports.act("upload", self.ports.backend.upload, self.upload_progress)

    def start(self) -> None:
        """Upload if need be, arm and launch the whole fleet: said first, done on `s` again."""
        state = self.ports.state()
        if state is None:
            return
        self.ports.confirm(start_question(state), "s", lambda: self.ports.act("start", self.ports.backend.start))

    def fault(self) -> None:
        backend, ports = self.ports.backend, self.ports
        faults = backend.faults()
        if not faults:
            ports.note("fault", "no simulated fleet here: faults are injected in `gcs demo`", "warning")
            return
        state = ports.state()
        injected = state.faults_injected if state is not None else ()
        if set(faults) <= set(injected):
            ports.note("fault", "every fault of the demo has been injected already", "warning")
            return

        def chosen(name: str | None) -> None:
            if name:
                ports.act(f"fault {name}", backend.inject_fault, name)

        ports.ask(FaultScreen(faults, injected), chosen)
