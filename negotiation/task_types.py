"""Task types by name, for configs: ``make_task("area", polygon=[...], deadline_s=...)``."""

from __future__ import annotations

from typing import Any

from negotiation.area import AreaTask
from negotiation.comm_range import CommRangeTask
from negotiation.foraging import ForagingTask
from negotiation.jobs import JobsTask
from negotiation.perimeter import PerimeterTask
from negotiation.targets import TargetPointsTask
from negotiation.task import Task

__all__ = ["TASK_TYPES", "make_task"]

TASK_TYPES: dict[str, type[Task]] = {
    "area": AreaTask,
    "foraging": ForagingTask,
    "comm_range": CommRangeTask,
    "perimeter": PerimeterTask,
    "target_points": TargetPointsTask,
    "jobs": JobsTask,
}


def make_task(type: str, **data: Any) -> Task:
    """Build a task of ``type`` (one of :data:`TASK_TYPES`) from its data keywords."""
    if type not in TASK_TYPES:
        raise ValueError(f"unknown task type {type!r}; allowed: {sorted(TASK_TYPES)}")
    return TASK_TYPES[type](**data)
