"""System 1's closed loop: run a compiled plan, monitor every clause online, log, recall.

``run(plan, env)`` executes the subtasks in order with STL-guided MPC (or any
:class:`Executor`), monitors each active clause with a robust-satisfaction-interval monitor,
writes a rolling history (JSON Lines, flushed per record) and, when a clause's robustness falls
below the recall threshold, recalls System 2 with structured :class:`Feedback`. Whole-task
:class:`Supervisor` s keep finished goals true and objects not being manipulated in place, and
the task is done only once the world has come to rest (the settle phase).

Importing this package does not import torch; :class:`MpcExecutor` loads
:mod:`stepstl.control` when it is built.
"""

from stepstl.runtime.config import COMPLETION, ON_SATISFIED, RunConfig
from stepstl.runtime.executors import (
    Executor,
    MpcExecutor,
    MpcExecutorConfig,
    Switcher,
    SwitchRule,
)
from stepstl.runtime.history import HistoryLog, read_history
from stepstl.runtime.invariants import (
    Check,
    KeptGoals,
    ObjectMotion,
    Observation,
    Supervisor,
    Undisturbed,
)
from stepstl.runtime.loop import (
    ActiveSubtask,
    Env,
    Episode,
    EpisodeRunner,
    EpisodeStatus,
    Recall,
    RecallHandler,
    SubtaskOutcome,
    SubtaskStatus,
    Switches,
    clause_formulas,
    clause_labels,
    default_supervisors,
    run,
)
from stepstl.runtime.records import Event, EventKind, Feedback, HistoryRecord, Reason
from stepstl.runtime.replan import Attempt, Replanner

__all__ = [
    "ActiveSubtask", "Check", "EpisodeRunner", "KeptGoals", "ObjectMotion", "Observation",
    "Supervisor", "Switches", "Undisturbed", "default_supervisors",
    "Attempt", "COMPLETION", "ON_SATISFIED", "Env", "Episode", "EpisodeStatus", "Event", "EventKind",
    "Executor", "Feedback", "HistoryLog", "HistoryRecord", "MpcExecutor", "MpcExecutorConfig",
    "Reason", "Recall", "RecallHandler", "Replanner", "RunConfig", "SubtaskOutcome", "SubtaskStatus",
    "SwitchRule", "Switcher", "clause_formulas", "clause_labels", "read_history", "run",
]
