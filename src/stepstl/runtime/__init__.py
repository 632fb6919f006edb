"""System 1's closed loop: run a compiled plan, monitor every clause online, log, recall.

``run(plan, env)`` executes the subtasks in order with STL-guided MPC (or any
:class:`Executor`), monitors each active clause with a robust-satisfaction-interval monitor,
writes a rolling history (JSON Lines, flushed per record) and, when a clause's robustness falls
below the recall threshold, recalls System 2 with structured :class:`Feedback`.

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
from stepstl.runtime.loop import (
    Env,
    Episode,
    EpisodeStatus,
    Recall,
    RecallHandler,
    SubtaskOutcome,
    SubtaskStatus,
    clause_formulas,
    clause_labels,
    run,
)
from stepstl.runtime.records import Event, EventKind, Feedback, HistoryRecord, Reason
from stepstl.runtime.replan import Attempt, Replanner

__all__ = [
    "Attempt", "COMPLETION", "ON_SATISFIED", "Env", "Episode", "EpisodeStatus", "Event", "EventKind",
    "Executor", "Feedback", "HistoryLog", "HistoryRecord", "MpcExecutor", "MpcExecutorConfig",
    "Reason", "Recall", "RecallHandler", "Replanner", "RunConfig", "SubtaskOutcome", "SubtaskStatus",
    "SwitchRule", "Switcher", "clause_formulas", "clause_labels", "read_history", "run",
]
