"""The console's answers to a repair proposal: approve, reject (the vehicles it halted keep holding and the
operator is asked what they do next), automatic repair on or off. A mixin of `ConsoleApp`."""

from __future__ import annotations

from gcs.console.choice_screen import Choice, ChoiceScreen
from gcs.console.proposal_card import ProposalCard


class RepairActions:
    """Repair decisions of `ConsoleApp` (it provides `backend`, `state`, `_act`, `note`)."""

    def on_proposal_card_decided(self, message: ProposalCard.Decided) -> None:
        if message.approve:
            self._act("approve", self.backend.approve, message.proposal)
        else:
            self._act("reject", self._reject, message.proposal)

    async def _reject(self, proposal: str) -> None:
        """Reject a repair; the vehicles it halted keep holding, and the operator is asked what they do next."""
        holding = await self.backend.reject(proposal)
        if not holding:
            return
        names = ", ".join(holding)

        def chosen(key: str | None) -> None:
            call = {"t": ("RTL", self.backend.rtl), "l": ("land", self.backend.land)}.get(key or "")
            if key == "n":
                self._act("replan", self.backend.replan)
            elif call is not None:
                for v in holding:
                    self._act(f"{call[0]} {v}", call[1], v)
            else:
                self.note("repair", f"{names} keep holding, out of the plan (t RTL, l land, n replan)", "warning")

        self.push_screen(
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

    def _decide(self, approve: bool) -> None:
        pending = self.state.pending() if self.state is not None else ()
        label = "approve" if approve else "reject"
        if not pending:
            self.note(label, "no repair proposal is waiting", "warning")
            return
        self._act(label, self.backend.approve if approve else self._reject, pending[0].id)

    def action_approve(self) -> None:
        self._decide(True)

    def action_reject(self) -> None:
        self._decide(False)

    def action_toggle_auto(self) -> None:
        on = not (self.state.auto_repair if self.state is not None else False)
        self._act("auto-repair", self.backend.set_auto_repair, on)
