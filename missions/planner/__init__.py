"""The CP-SAT team planner: build a model from a Mission (`model`, `capacity`, `travel_pairs`, `greedy`,
`hints`), solve it (`solve`, `solver`, `explain`), extract an immutable Schedule (`extract`)."""

from missions.planner.config import Boundary, Perturbation, PlannerConfig
from missions.planner.explain import explain_infeasibility
from missions.planner.extract import goals_met, objective_value
from missions.planner.solve import plan

__all__ = [
    "Boundary",
    "Perturbation",
    "PlannerConfig",
    "explain_infeasibility",
    "goals_met",
    "objective_value",
    "plan",
]
