"""The System 2 interface: a planner turns a request into a :class:`~stepstl.spec.TaskSpec`.

A :class:`PlanRequest` carries what the seed's System 2 sees: the instruction, the scene (entities,
roles, live poses), an optional camera image, the skill and predicate catalog, and -- after a
recall -- a :class:`RecallContext` (previous spec, active STL formulas, history excerpt,
structured feedback, validation issues). Two planners implement :class:`Planner`:
``RuleBasedPlanner`` (offline formalizer, the default) and ``LLMPlanner`` (any
OpenAI-compatible endpoint).

Contract every planner keeps:

* ``plan(request)`` returns a spec that passes :func:`stepstl.spec.validate` against the
  request's catalog and scene, or raises a :class:`~stepstl.errors.PlannerError` saying why.
  It never returns a partial plan of an instruction it could not fully map.
* With ``request.recall`` set, the returned spec is the *remaining* task: subtasks of the previous
  spec before ``recall.completed`` are done and are not repeated; task-anchored timings keep
  their meaning (seconds since the whole task started). Targeted changes are listed in
  ``spec.revisions`` (path, old, new, reason).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

from stepstl.errors import PlannerError
from stepstl.skills import Catalog, default_catalog
from stepstl.spec import Issue, TaskSpec
from stepstl.world.scene import Scene


@dataclass(frozen=True)
class RecallContext:
    """What System 1 hands back to System 2 on a recall (the seed's recall context).

    Attributes:
        previous: the spec whose compiled plan was executing.
        completed: how many of ``previous.subtasks`` have completed; the remaining task starts
            at this index.
        feedback: the structured feedback (``stepstl.runtime.Feedback``: reason, subtask,
            constraint clause with its ``source`` JSON path in ``previous``, label, rho_lo,
            rho_hi, margin, threshold, step, local_step, signals, robot, scene); None when the
            planner is re-asked only because its last answer failed validation.
        formulas: the active STL formula of every subtask of the previous plan, as text.
        history: the history log excerpt, oldest first (``HistoryRecord.to_dict()`` dicts).
        issues: validation issues of the planner's previous answer (the repair round).
        attempt: 1 for the first recall of an episode, then 2, ...
    """

    previous: TaskSpec
    completed: int = 0
    feedback: Any | None = None
    formulas: tuple[str, ...] = ()
    history: tuple[Mapping[str, Any], ...] = ()
    issues: tuple[Issue, ...] = ()
    attempt: int = 1

    def __post_init__(self) -> None:
        if not isinstance(self.previous, TaskSpec):
            raise PlannerError(
                f"RecallContext.previous must be a TaskSpec, got {type(self.previous).__name__}"
            )
        n = len(self.previous.subtasks)
        if not 0 <= self.completed <= n:
            raise PlannerError(
                f"RecallContext.completed must be in 0..{n} (the previous spec has {n} "
                f"subtasks), got {self.completed}"
            )
        object.__setattr__(self, "formulas", tuple(self.formulas))
        object.__setattr__(self, "history", tuple(self.history))
        object.__setattr__(self, "issues", tuple(self.issues))

    def remaining(self) -> TaskSpec:
        """``previous`` without its completed subtasks (revisions kept)."""
        return remaining_spec(self.previous, self.completed)


@dataclass(frozen=True)
class PlanRequest:
    """Everything a planner may use.

    Attributes:
        instruction: the user's instruction, verbatim.
        scene: the scene with live poses.
        catalog: the skill catalog (default: the built-in one).
        image: an optional camera image: PNG/JPEG bytes, or an ``(H, W, 3)`` uint8 array.
        recall: set when System 1 recalls System 2 (see :class:`RecallContext`).
    """

    instruction: str
    scene: Scene
    catalog: Catalog = field(default_factory=default_catalog)
    image: Any | None = None
    recall: RecallContext | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.instruction, str) or not self.instruction.strip():
            raise PlannerError(
                f"the instruction must be a non-empty string, got {self.instruction!r}; "
                "e.g. 'put the red cube 8 cm left of the pink mug'"
            )
        if not isinstance(self.scene, Scene):
            raise PlannerError(
                f"PlanRequest.scene must be a stepstl.world.Scene, got {type(self.scene).__name__}"
            )
        if not isinstance(self.catalog, Catalog):
            raise PlannerError(
                f"PlanRequest.catalog must be a stepstl.skills.Catalog, got "
                f"{type(self.catalog).__name__}"
            )
        if self.recall is not None and not isinstance(self.recall, RecallContext):
            raise PlannerError(
                f"PlanRequest.recall must be a RecallContext, got {type(self.recall).__name__}"
            )


@runtime_checkable
class Planner(Protocol):
    """System 2: ``plan(request) -> TaskSpec`` (see the module docstring for the contract)."""

    name: str

    def plan(self, request: PlanRequest) -> TaskSpec: ...


def remaining_spec(spec: TaskSpec, completed: int) -> TaskSpec:
    """``spec`` with its first ``completed`` subtasks removed (at least one subtask is kept)."""
    if not 0 <= completed < len(spec.subtasks):
        raise PlannerError(
            f"cannot drop {completed} completed subtasks of a spec with {len(spec.subtasks)}; "
            "at least one subtask must remain"
        )
    return spec.model_copy(update={"subtasks": list(spec.subtasks[completed:])})


def planner_names() -> tuple[str, ...]:
    """Names :func:`make_planner` accepts."""
    return ("rules", "llm")


def make_planner(name: str = "rules", **options: Any) -> Planner:
    """A planner by name: ``"rules"`` (offline formalizer) or ``"llm"`` (OpenAI-compatible).

    ``options`` go to the planner's constructor (e.g. ``model=``, ``base_url=`` for ``"llm"``).
    """
    if name == "rules":
        from stepstl.planner.rules import RuleBasedPlanner

        return RuleBasedPlanner(**options)
    if name == "llm":
        from stepstl.planner.llm import LLMPlanner

        return LLMPlanner(**options)
    raise PlannerError(
        f"unknown planner {name!r}; expected one of {', '.join(planner_names())}"
    )
