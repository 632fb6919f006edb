"""TaskSpec -> Plan (STL over named predicate channels) and deterministic consistency checks."""

from stepstl.compiler.compile import compile_plan
from stepstl.compiler.consistency import ConsistencyCheck, check_consistency
from stepstl.compiler.plan import SUBTASK, TASK, Clause, Motion, Plan, PlanSubtask, Window

__all__ = [
    "SUBTASK", "TASK", "Clause", "ConsistencyCheck", "Motion", "Plan", "PlanSubtask", "Window",
    "check_consistency", "compile_plan",
]
