"""The run's records (see `base`): one frozen dataclass per kind, in `run`, `events`, `operator` and `survey`, each
registered in `KINDS` by its definition; `reading` reads a JSON line back."""

# the star imports are the point: a record class is named once, where it is defined
from gcs.execution.records.base import KINDS, OMIT, Record, key
from gcs.execution.records.events import *  # noqa: F403
from gcs.execution.records.operator import *  # noqa: F403
from gcs.execution.records.reading import OtherRecord, from_json
from gcs.execution.records.run import *  # noqa: F403
from gcs.execution.records.survey import *  # noqa: F403

# the names not star-imported (the record classes are the star imports' own)
__all__ = ["KINDS", "OMIT", "OtherRecord", "Record", "from_json", "key"]
