"""Mission item files for other tools: QGC WPL 110 (`.waypoints`) and QGroundControl `.plan` JSON."""

from vehicles.files.errors import ItemsFileError
from vehicles.files.qgc_plan import PlanFile, dumps_plan, loads_plan, read_plan, write_plan
from vehicles.files.wpl import dumps_wpl, loads_wpl, read_wpl, write_wpl

__all__ = [
    "ItemsFileError",
    "PlanFile",
    "dumps_plan",
    "dumps_wpl",
    "loads_plan",
    "loads_wpl",
    "read_plan",
    "read_wpl",
    "write_plan",
    "write_wpl",
]
