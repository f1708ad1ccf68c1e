"""The console's answers to a repair proposal: approve, reject (the vehicles it halted keep holding and the
operator is asked what they do next), automatic repair on or off."""

from __future__ import annotations

from gcs.console.choice_screen import Choice, ChoiceScreen
from gcs.console.ports import Handlers, Ports


class RepairKeys:
    """Given the app's ports; a proposal card's buttons come here through the app too (`decided`)."""

    def __init__(self, ports: Ports) -> None:
        self.ports = ports

    def handlers(self) -> Handlers:
        return {
            "approve": lambda: self._oldest(True),
            "reject": lambda: self._oldest(False),
            "toggle_auto": self.toggle_auto,
        }

    def decided(self, proposal: str, approve: bool) -> None:
        if approve:
            self.ports.act("approve", self.ports.backend.approve, proposal)
        else:
            self.ports.act("reject", self._reject, proposal)

    def _oldest(self, approve: bool) -> None:
        state = self.ports.state()
        pending = state.pending() if state is not None else ()
        label = "approve" if approve else "reject"
        if not pending:
            self.ports.note(label, "no repair proposal is waiting", "warning")
            return
        self.decided(pending[0].id, approve)

    async def _reject(self, proposal: str) -> None:
        """Reject a repair; the vehicles it halted keep holding, and the operator is asked what they do next."""
        backend, ports = self.ports.backend, self.ports
        holding = await backend.reject(proposal)
        if not holding:
            return
        names = ", ".join(holding)

        def chosen(key: str | None) -> None:
            call = {"t": ("RTL", backend.rtl), "l": ("land", backend.land)}.get(key or "")
            if key == "n":
                ports.act("replan", backend.replan)
            elif call is not None:
                for v in holding:
                    ports.act(f"{call[0]} {v}", call[1], v)
            else:
                ports.note("repair", f"{names} keep holding, out of the plan (t RTL, l land, n replan)", "warning")

        ports.ask(
            ChoiceScreen(
                f"Repair {proposal} rejected: {names} keep holding where they are. What now?",
                (
                    Choice(key="h", label="keep holding (decide later: t RTL, l land, d disarm, n replan)"),
                    Choice(key="t", label=f"RTL {names}"),
                    Choice(key="l", label=f"land {names}"),
                    Choice(key="n", label="replan the rest of the mission (resumes them)"),
                ),
            ),
            chosen,
        )

    def toggle_auto(self) -> None:
        state = self.ports.state()
        on = not (state.auto_repair if state is not None else False)
        self.ports.act("auto-repair", self.ports.backend.set_auto_repair, on)
