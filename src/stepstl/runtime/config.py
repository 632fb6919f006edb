"""Settings of the execution loop (:func:`stepstl.runtime.run`)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from stepstl.errors import RuntimeLoopError

#: What the loop does when a subtask completes: advance, or hand to the recall handler.
ON_SATISFIED = ("next", "replan")
#: When a subtask counts as complete (see :class:`RunConfig`).
COMPLETION = ("goal", "formula")


@dataclass(frozen=True)
class RunConfig:
    """Settings of :func:`stepstl.runtime.run`.

    Args:
        history_length: L, the number of records the in-memory rolling history keeps (>= 1).
            The JSON Lines file, when ``history_path`` is set, keeps every record.
        history_path: JSON Lines file written as the run goes (one record a line, flushed),
            or None for none.
        overwrite: replace an existing ``history_path`` (default: refuse, raising
            :class:`~stepstl.errors.OutputExistsError` before anything runs).
        max_steps: step budget of one subtask; when it runs out before completion the loop
            recalls with a timeout (>= 1).
        recall_threshold: a clause is violated when the upper bound of its robustness
            interval falls below this (metres; 0 = the formula's own boolean meaning).
        on_satisfied: ``"next"`` advances to the next subtask; ``"replan"`` hands a completed
            subtask to the recall handler, which may return a new plan.
        completion: ``"goal"`` -- the subtask is complete once every goal clause is satisfied
            (rho_lo > 0) and no clause is violated: safety windows (``G``) still open do not hold
            the robot back; ``"formula"`` -- only once the whole subtask formula is satisfied,
            which for a ``G[0,b]`` clause means after ``b`` steps.
        max_recalls: recalls after a violation or timeout that are put to the handler; the one
            after that fails the episode whatever a handler would say.
    """

    history_length: int = 500
    history_path: str | Path | None = None
    overwrite: bool = False
    max_steps: int = 600
    recall_threshold: float = 0.0
    on_satisfied: str = "next"
    completion: str = "goal"
    max_recalls: int = 3

    def __post_init__(self) -> None:
        for name in ("history_length", "max_steps"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise RuntimeLoopError(f"RunConfig.{name} must be an integer >= 1, got {v!r}")
        v = self.max_recalls
        if isinstance(v, bool) or not isinstance(v, int) or v < 0:
            raise RuntimeLoopError(f"RunConfig.max_recalls must be an integer >= 0, got {v!r}")
        t = self.recall_threshold
        if isinstance(t, bool) or not isinstance(t, (int, float)) or not math.isfinite(t):
            raise RuntimeLoopError(
                f"RunConfig.recall_threshold must be a finite number of metres, got {t!r}"
            )
        if self.on_satisfied not in ON_SATISFIED:
            raise RuntimeLoopError(
                f"RunConfig.on_satisfied must be one of {', '.join(map(repr, ON_SATISFIED))}, "
                f"got {self.on_satisfied!r}"
            )
        if self.completion not in COMPLETION:
            raise RuntimeLoopError(
                f"RunConfig.completion must be one of {', '.join(map(repr, COMPLETION))}, "
                f"got {self.completion!r}"
            )
        if not isinstance(self.overwrite, bool):
            raise RuntimeLoopError(
                f"RunConfig.overwrite must be True or False, got {self.overwrite!r}"
            )
