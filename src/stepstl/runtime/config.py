"""Settings of the execution loop (:func:`stepstl.runtime.run`)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from stepstl.errors import RuntimeLoopError

#: What the loop does when a subtask completes: advance, or hand to the recall handler.
ON_SATISFIED = ("next", "replan")
#: When a subtask counts as complete (see :class:`RunConfig`).
COMPLETION = ("goal", "formula", "reached")


@dataclass(frozen=True)
class RunConfig:
    """Settings of :func:`stepstl.runtime.run`.

    Args:
        history_length: L, the recall history: an integer number of records (>= 1) or a
            duration such as ``"10 s"`` (converted with the plan's ``dt``, see
            :meth:`history_records`). One setting used all the way: the loop's rolling buffer,
            what a recall hands the planner (:class:`~stepstl.runtime.Replanner`), what the LLM
            prompt summarizes and what the offline repair reads. The JSON Lines file, when
            ``history_path`` is set, keeps every record.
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
            which for a ``G[0,b]`` clause means after ``b`` steps; ``"reached"`` -- once every
            goal clause's body without its temporal operators holds at the current sample (the
            cost baseline, which has no windows: :mod:`stepstl.compiler.cost`).
        clause_recall: a violated clause of the active subtask recalls (default). False: the
            clause monitors still record robustness and decide completion, but only a
            supervisor's check (the cost baseline's :class:`~stepstl.runtime.cost.CostSupervisor`)
            or a timeout recalls.
        max_recalls: recalls after a violation or timeout that are put to the handler; the one
            after that fails the episode whatever a handler would say.
        settle_speed: objects are at rest below this speed, m/s. The task is done only once
            every object is at rest after the last subtask completed (the settle phase: the arm
            holds still), and the finished goals are judged on that settled state.
        settle_window: seconds of observations over which positions are smoothed and speeds
            estimated (a least-squares slope: pose noise of 3 mm per axis reads as about
            4 mm/s at the default 0.5 s; see :class:`~stepstl.runtime.invariants.ObjectMotion`).
            An object just let go is at rest only once a whole window after the release has been
            observed, so the task ends at least this long after the last release.
        settle_timeout: seconds the settle phase may last; objects still moving then end it
            with a timeout recall (0: judge the goals at the completing step).
        disturb_threshold: displacement of an object that is not being manipulated, m, beyond
            which it counts as disturbed by the robot (a violation of the whole-task
            ``undisturbed`` invariant; see :mod:`stepstl.runtime.invariants`).
        keep_goals: a completed subtask's goal stays an invariant for the rest of the task.
        undisturbed: objects not being manipulated must not be displaced by the robot.
    """

    history_length: int | str = 500
    history_path: str | Path | None = None
    overwrite: bool = False
    max_steps: int = 600
    recall_threshold: float = 0.0
    on_satisfied: str = "next"
    completion: str = "goal"
    max_recalls: int = 3
    settle_speed: float = 0.02
    settle_window: float = 0.5
    settle_timeout: float = 3.0
    disturb_threshold: float = 0.01
    keep_goals: bool = True
    undisturbed: bool = True
    clause_recall: bool = True

    def __post_init__(self) -> None:
        self._history_seconds()  # a bad duration is refused here, not at the first recall
        for name in ("max_steps",) + (() if isinstance(self.history_length, str)
                                      else ("history_length",)):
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
        for name in ("overwrite", "keep_goals", "undisturbed", "clause_recall"):
            if not isinstance(getattr(self, name), bool):
                raise RuntimeLoopError(
                    f"RunConfig.{name} must be True or False, got {getattr(self, name)!r}"
                )
        for name, unit, zero_ok in (("settle_speed", "m/s", False), ("settle_window", "s", False),
                                    ("settle_timeout", "s", True),
                                    ("disturb_threshold", "m", False)):
            v = getattr(self, name)
            if (isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v)
                    or v < 0 or (v == 0 and not zero_ok)):
                raise RuntimeLoopError(
                    f"RunConfig.{name} must be a finite number of {unit} "
                    f"{'>= 0' if zero_ok else '> 0'}, got {v!r}"
                )

    def _history_seconds(self) -> float | None:
        v = self.history_length
        if not isinstance(v, str):
            return None
        from stepstl.skills.units import UnitProblem, quantity

        s = quantity(v, "duration")
        if isinstance(s, UnitProblem) or s <= 0:
            raise RuntimeLoopError(
                f"RunConfig.history_length must be a number of records (an integer >= 1) or a "
                f"positive duration such as '10 s', got {v!r}"
            )
        return float(s)

    def history_records(self, dt: float) -> int:
        """L in records for a plan of time step ``dt`` (a duration rounds up, at least 1)."""
        seconds = self._history_seconds()
        if seconds is None:
            return int(self.history_length)
        return max(1, math.ceil(seconds / dt - 1e-9))

    def steps(self, seconds: float, dt: float) -> int:
        """``seconds`` in control steps of ``dt`` (rounded, at least 1 unless ``seconds`` is 0)."""
        return 0 if seconds == 0 else max(1, round(seconds / dt))
