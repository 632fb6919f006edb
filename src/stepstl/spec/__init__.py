"""Task specifications: the pydantic schema (with JSON Schema export) and static validation."""

from stepstl.spec.issues import Issue, format_issues
from stepstl.spec.schema import (
    Avoid, Constraint, Deadline, DistanceBand, GoalPosition, HoldFor, MaxHeight, MinLift, NotBefore,
    Region, Revision, SafeHeight, SpeedLimit, Subtask, TaskSpec, TimeWindow, task_spec_json_schema,
)
from stepstl.spec.validate import (
    ResolvedConstraint, ResolvedSpec, ResolvedSubtask, resolve, validate,
)

__all__ = [
    "Avoid", "Constraint", "Deadline", "DistanceBand", "GoalPosition", "HoldFor", "Issue",
    "MaxHeight", "MinLift", "NotBefore", "Region",
    "ResolvedConstraint", "Revision", "ResolvedSpec", "ResolvedSubtask", "SafeHeight", "SpeedLimit",
    "Subtask", "TaskSpec", "TimeWindow", "format_issues", "resolve", "task_spec_json_schema",
    "validate",
]
