"""System 2: planners that turn an instruction into a task spec, and repair it after a recall.

``RuleBasedPlanner`` (``stepstl.planner.rules``) is the offline formalizer and the default;
``LLMPlanner`` (``stepstl.planner.llm``) talks to any OpenAI-compatible endpoint. Both follow
the contract in :mod:`stepstl.planner.base`.
"""

from stepstl.planner.base import (
    Planner,
    PlanRequest,
    RecallContext,
    make_planner,
    planner_names,
    remaining_spec,
)

__all__ = [
    "PlanRequest", "Planner", "RecallContext", "make_planner", "planner_names", "remaining_spec",
]
