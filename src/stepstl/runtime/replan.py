"""Replanning: System 1's recall handed to a System 2 planner (the seed's recall loop).

:class:`Replanner` is a :data:`~stepstl.runtime.RecallHandler`. On a recall it builds the
recall context (previous spec, how many subtasks completed, the active STL formulas, the history
excerpt and the structured Feedback), asks the planner for the *remaining* task against the
live scene snapshot, validates and compiles it, and returns the new plan -- or None when the
planner gives up, which ends the episode with the feedback. Every attempt is kept in
:attr:`Replanner.attempts` and its revisions go into the loop's ``replan`` event, so the history
log shows which feedback caused which change.
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass
from collections.abc import Callable
from typing import Any

from stepstl.compiler import check_consistency, compile_plan
from stepstl.compiler.plan import Plan
from stepstl.errors import PlannerError, SpecError
from stepstl.planner.base import Planner, PlanRequest, RecallContext
from stepstl.runtime.records import Feedback, Reason
from stepstl.spec import TaskSpec, format_issues

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Attempt:
    """One recall put to the planner.

    Attributes:
        attempt: 1, 2, ... within the episode.
        feedback: what caused it.
        spec: the revised remaining task (None when the planner failed).
        error: why the planner failed (None on success).
        consistency: consistency issues of the new plan (reported, not blocking).
    """

    attempt: int
    feedback: Feedback
    spec: TaskSpec | None
    error: str | None = None
    consistency: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return {
            "attempt": self.attempt, "feedback": self.feedback.text(),
            "revisions": [] if self.spec is None else
            [r.model_dump(mode="json") for r in self.spec.revisions],
            "subtasks": [] if self.spec is None else [s.description for s in self.spec.subtasks],
            "error": self.error, "consistency": list(self.consistency),
        }


class Replanner:
    """A recall handler backed by a planner.

    Args:
        planner: System 2 (e.g. ``make_planner("rules")``).
        request: the original request (instruction, scene, catalog, image).
        spec: the spec whose plan the loop starts with.
        image: ``() -> image`` called on every recall for the current camera image sent with
            the new snapshot (a VLM planner sees the scene as it is now); None keeps the
            original request's image.
    """

    def __init__(self, planner: Planner, request: PlanRequest, spec: TaskSpec, *,
                 image: Callable[[], Any] | None = None) -> None:
        if not isinstance(request, PlanRequest):
            raise PlannerError(f"Replanner needs the original PlanRequest, got {type(request).__name__}")
        self.planner = planner
        self.request = request
        self.image = image
        self.spec = spec
        self.attempts: list[Attempt] = []

    @property
    def last_revisions(self) -> list[dict[str, Any]]:
        """Revisions of the latest successful attempt (for the loop's replan event)."""
        last = self.attempts[-1] if self.attempts else None
        if last is None or last.spec is None:
            return []
        return [r.model_dump(mode="json") for r in last.spec.revisions]

    def __call__(self, recall: Any) -> Plan | None:
        fb = recall.feedback
        completed = fb.subtask + (1 if fb.reason is Reason.COMPLETED else 0)
        if completed >= len(self.spec.subtasks):
            return None  # nothing left: the loop advances past the last subtask
        context = RecallContext(
            previous=self.spec, completed=completed, feedback=fb,
            formulas=tuple(str(s.formula) for s in recall.plan.subtasks),
            history=tuple(r.to_dict() for r in recall.history),  # L = RunConfig.history_length
            attempt=recall.attempt,
        )
        image = self.request.image if self.image is None else self.image()
        request = dataclasses.replace(self.request, scene=fb.scene, recall=context, image=image)
        try:
            spec = self.planner.plan(request)
            plan = compile_plan(spec, request.catalog, fb.scene)
        except (PlannerError, SpecError) as exc:
            log.warning("replanning attempt %d failed: %s", recall.attempt, exc)
            self.attempts.append(Attempt(recall.attempt, fb, None, error=str(exc)))
            return None
        held = fb.robot.get("held")
        # the plan continues mid-task: an object already in the gripper needs no pick first
        issues = [i for i in check_consistency(plan, fb.scene)
                  if not (i.code == "not_held" and held is not None and held in i.received)]
        if issues:
            log.warning("replanned spec has consistency issues:\n%s", format_issues(issues))
        self.attempts.append(Attempt(recall.attempt, fb, spec,
                                     consistency=tuple(str(i) for i in issues)))
        self.spec = spec
        log.info("replanned (attempt %d): %d subtasks, %d revisions", recall.attempt,
                 len(spec.subtasks), len(spec.revisions))
        return plan
