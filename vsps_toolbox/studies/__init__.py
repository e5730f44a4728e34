"""Studies: configurations x variations run on one runner (:mod:`.runner`)."""

from .cache import ResultCache
from .runner import JSON, Codec, StudyResults, StudyStore, Task, run

__all__ = ["Task", "Codec", "JSON", "StudyStore", "StudyResults", "ResultCache", "run"]
