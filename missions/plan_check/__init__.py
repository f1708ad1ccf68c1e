"""Does a saved plan still fit its mission file? Pure re-checks (`check`: tasks, vehicles, goals; `travel`: legs)."""

from missions.plan_check.check import PlanMismatchError, check_plan, ensure_fits

__all__ = ["PlanMismatchError", "check_plan", "ensure_fits"]
