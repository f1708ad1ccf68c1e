"""The Petri-net team plan: the plan net of a schedule, its reduction into a hierarchical team plan,
the agenticity hierarchy and the projection onto agents (paper: Bonnet-Torrès & Tessier 2006)."""

from __future__ import annotations

from collections.abc import Mapping

from missions.model import Mission
from missions.net.analysis import check_invariants, incidence, state_equation
from missions.net.build import build_net
from missions.net.hierarchy import (
    TeamPlan,
    agenticity,
    agenticity_hierarchy,
    organisations,
    team_plan,
)
from missions.net.names import format_name, parse_name
from missions.net.petri import PlaceInfo, PlanNet, TransitionInfo, enabled, fire, replay, route, routes
from missions.net.projection import AgentPlan, project
from missions.net.reduce import reduce_net
from missions.schedule import Schedule

__all__ = [
    "AgentPlan",
    "PlaceInfo",
    "PlanNet",
    "TeamPlan",
    "TransitionInfo",
    "agenticity",
    "agenticity_hierarchy",
    "build_net",
    "check_invariants",
    "enabled",
    "fire",
    "format_name",
    "incidence",
    "organisations",
    "parse_name",
    "project",
    "reduce_net",
    "replay",
    "route",
    "routes",
    "state_equation",
    "team_plan",
    "team_plan_of",
]


def team_plan_of(
    schedule: Schedule, mission: Mission | None = None, *, branches: Mapping[str, Schedule] | None = None
) -> TeamPlan:
    """Schedule → plan net → reduction → hierarchical team plan, in one call."""
    return team_plan(build_net(schedule, mission, branches=branches))
