"""Load and validate `mission.yaml`: every mistake reported at once, with its key path and line.

`read` reads the file and its YAML, `document` the whole file through the section readers (`places`,
`vehicles`, `tasks`, `events`); `reader` holds the typed readers of raw values, `suggest` the "did you mean"."""

from missions.loader.document import TOP_KEYS
from missions.loader.events import EVENT_KINDS
from missions.loader.read import MissionCheck, load_mission, parse_mission
from missions.loader.reader import MAX_ENTRIES, MAX_NAME
from missions.loader.tasks import RECIPE_KEYS, TASK_KEYS
from missions.loader.vehicles import FIRMWARES, KINDS, LINK_SCHEMES, VEHICLE_KEYS, link_problem

__all__ = [
    "EVENT_KINDS",
    "FIRMWARES",
    "KINDS",
    "LINK_SCHEMES",
    "MAX_ENTRIES",
    "MAX_NAME",
    "RECIPE_KEYS",
    "TASK_KEYS",
    "TOP_KEYS",
    "VEHICLE_KEYS",
    "MissionCheck",
    "link_problem",
    "load_mission",
    "parse_mission",
]
