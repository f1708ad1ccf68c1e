"""Mission model, planner, Petri-net team plan, projection and repair (no I/O beyond YAML)."""

from missions.errors import ElaiaError, MissionFileError, NetError, PlanningError, Problem
from missions.loader import load_mission, parse_mission
from missions.model import (
    Colour,
    Event,
    Goal,
    Map,
    Mission,
    Origin,
    Recipe,
    Road,
    Task,
    Vehicle,
    Weights,
    Window,
)
from missions.schedule import Schedule, ScheduledTask, TravelLeg

__all__ = [
    "Colour",
    "ElaiaError",
    "Event",
    "Goal",
    "Map",
    "Mission",
    "MissionFileError",
    "NetError",
    "Origin",
    "PlanningError",
    "Problem",
    "Recipe",
    "Road",
    "Schedule",
    "ScheduledTask",
    "Task",
    "TravelLeg",
    "Vehicle",
    "Weights",
    "Window",
    "load_mission",
    "parse_mission",
]
