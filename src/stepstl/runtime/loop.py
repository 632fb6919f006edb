"""The System 1 closed loop: execute a compiled plan, monitor it, log it, recall on failure.

Per control step of the active subtask (DESIGN.md, "Data flow")::

    scene = env.observe(); state = env.robot_state()     live poses: references re-bind
    z_t = subtask.signals(state, scene)                   the signal sample
    verdicts = monitor each clause, and the formula       robust satisfaction intervals
    events: violation (a clause's rho_hi < threshold) -> recall with Feedback
            completion (see RunConfig.completion)      -> next subtask, or recall to replan
            timeout (RunConfig.max_steps)              -> recall with Feedback
            switch (SwitchRule trigger / hand-back)    -> the other executor starts
    history.append(record)                                flushed to JSON Lines
    action = executor.act(scene, state, subtask, k); env.step(action)

Time anchors: a subtask that becomes active at task step ``s`` is monitored and optimized with
``subtask.formula_at(s)``, which shifts its task-anchored windows onto its own clock. A
completed subtask hands over at the same step: the next subtask's first sample is the
observation that completed the previous one.

Only the clauses attached to the active subtask (its goal, its local constraints and the global
ones the compiler copied into it) are monitored; clauses of other subtasks are not.
"""

from __future__ import annotations

import logging
import statistics
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from enum import Enum
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from stepstl.compiler.plan import Plan, PlanSubtask
from stepstl.errors import RuntimeLoopError, one_of
from stepstl.runtime.config import RunConfig
from stepstl.runtime.executors import Executor, Switcher, SwitchRule
from stepstl.runtime.history import HistoryLog
from stepstl.runtime.records import (
    Event,
    EventKind,
    Feedback,
    HistoryRecord,
    Reason,
    observation_summary,
    robot_summary,
)
from stepstl.stl.ast import And, Formula
from stepstl.stl.monitor import Monitor, Status, Verdict
from stepstl.stl.robustness import robustness
from stepstl.world.scene import Scene
from stepstl.world.state import RobotState

log = logging.getLogger(__name__)


class Env(Protocol):
    """What the loop needs of an environment (``stepstl.sim.TabletopEnv`` is one)."""

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> Any: ...

    def step(self, action: np.ndarray) -> Any: ...

    def observe(self) -> Scene: ...

    def robot_state(self) -> RobotState: ...


class EpisodeStatus(str, Enum):
    """How an episode ended."""

    SUCCEEDED = "succeeded"  # every subtask completed
    FAILED = "failed"        # a recall went unanswered (no handler, handler gave up, limit)


class SubtaskStatus(str, Enum):
    """How one activation of a subtask ended."""

    COMPLETED = "completed"
    VIOLATED = "violated"
    TIMED_OUT = "timed_out"


@dataclass(frozen=True)
class SubtaskOutcome:
    """One activation of a subtask.

    Attributes:
        index, skill, description: the subtask.
        status: see :class:`SubtaskStatus`.
        start_step, end_step: task steps of its first and last samples.
        executors: executors that acted, in order of first use.
        robustness: exact robustness of the active formula on the samples recorded while the
            subtask was active (finite-trace convention: windows cut at the last sample).
        clause_robustness: the same per clause label.
        verdict: the whole formula's online interval at the last sample.
    """

    index: int
    skill: str
    description: str
    status: SubtaskStatus
    start_step: int
    end_step: int
    executors: tuple[str, ...]
    robustness: float
    clause_robustness: Mapping[str, float]
    verdict: Verdict

    @property
    def steps(self) -> int:
        return self.end_step - self.start_step + 1


@dataclass(frozen=True)
class Recall:
    """What a recall handler receives.

    Attributes:
        feedback: the structured feedback.
        plan: the plan being executed.
        history: the last L history records (oldest first).
        attempt: 1 for the first recall of the episode, then 2, ... (recalls after completions,
            with ``on_satisfied="replan"``, count too, but only failures use up
            ``RunConfig.max_recalls``).
    """

    feedback: Feedback
    plan: Plan
    history: tuple[HistoryRecord, ...]
    attempt: int


#: A recall handler: a new plan to continue with (from the current step), or None to give up
#: (a violation or timeout then fails the episode; after a completion the loop just advances).
RecallHandler = Callable[[Recall], "Plan | None"]


@dataclass(frozen=True)
class Episode:
    """Result of :func:`run`.

    Attributes:
        status: see :class:`EpisodeStatus`.
        outcomes: every subtask activation, in order.
        events: every event, in order.
        history: the last L history records.
        feedback: the feedback of the recall that ended a failed episode (None on success).
        steps: control steps executed (actions sent to the environment).
        act_times_s: wall time of every executor call, seconds.
        history_path: the JSON Lines file, or None.
        plan: the plan executed last (after replanning, the handler's).
    """

    status: EpisodeStatus
    outcomes: tuple[SubtaskOutcome, ...]
    events: tuple[Event, ...]
    history: tuple[HistoryRecord, ...]
    feedback: Feedback | None
    steps: int
    act_times_s: tuple[float, ...]
    history_path: Path | None
    plan: Plan

    @property
    def succeeded(self) -> bool:
        return self.status is EpisodeStatus.SUCCEEDED

    def events_of(self, kind: EventKind) -> tuple[Event, ...]:
        return tuple(e for e in self.events if e.kind is kind)

    @property
    def median_act_time_s(self) -> float:
        return statistics.median(self.act_times_s) if self.act_times_s else float("nan")


def clause_labels(subtask: PlanSubtask) -> tuple[str, ...]:
    """Labels of a subtask's clauses in history records: ``"<index>.<kind>"``."""
    return tuple(f"{i}.{c.kind}" for i, c in enumerate(subtask.clauses))


def clause_formulas(subtask: PlanSubtask, start_step: int) -> tuple[Formula, ...]:
    """Each clause's formula on the clock of a subtask activated at ``start_step``."""
    phi = subtask.formula_at(start_step)
    parts = phi.args if len(subtask.clauses) > 1 and isinstance(phi, And) else (phi,)
    if len(parts) != len(subtask.clauses):  # pragma: no cover - guards the compiler's contract
        raise RuntimeLoopError(
            f"subtask {subtask.index}: formula_at gave {len(parts)} conjuncts for "
            f"{len(subtask.clauses)} clauses"
        )
    return tuple(parts)


class _Active:
    """Monitors and recorded samples of the active subtask."""

    def __init__(self, subtask: PlanSubtask, start: int, threshold: float) -> None:
        self.subtask = subtask
        self.start = start
        self.formula = subtask.formula_at(start)
        self.labels = clause_labels(subtask)
        self.parts = clause_formulas(subtask, start)
        self.monitors = [Monitor(p, threshold=threshold) for p in self.parts]
        self.whole = Monitor(self.formula, threshold=threshold)
        self.samples: dict[str, list[float]] = {ch: [] for ch in subtask.channels}
        # what completion waits for: the goal, and a min_lift clause (F: the object raised at
        # some time during the carry), which is an event of the subtask too
        self.goals = [i for i, c in enumerate(subtask.clauses) if c.kind in ("goal", "min_lift")]
        self.verdicts: list[Verdict] = []
        self.whole_verdict: Verdict | None = None

    def update(self, z: Mapping[str, float]) -> None:
        for ch in self.samples:
            self.samples[ch].append(z[ch])
        self.verdicts = [m.update(z) for m in self.monitors]
        self.whole_verdict = self.whole.update(z)

    def robustness(self) -> dict[str, tuple[float, float]]:
        out = {lab: (v.rho_lo, v.rho_hi) for lab, v in zip(self.labels, self.verdicts)}
        out["formula"] = (self.whole_verdict.rho_lo, self.whole_verdict.rho_hi)
        return out

    def violated(self) -> int | None:
        bad = [i for i, v in enumerate(self.verdicts) if v.status is Status.VIOLATED]
        return min(bad, key=lambda i: self.verdicts[i].rho_hi) if bad else None

    def complete(self, mode: str) -> bool:
        if mode == "formula" or not self.goals:
            return self.whole_verdict.status is Status.SATISFIED
        return all(self.verdicts[i].status is Status.SATISFIED for i in self.goals)

    def least_robust_open(self) -> int:
        """The clause a timeout blames: an unmet goal first, else the least robust open one."""
        open_ = [i for i, v in enumerate(self.verdicts) if v.status is not Status.SATISFIED]
        goals = [i for i in open_ if i in self.goals]
        pool = goals or open_ or list(range(len(self.verdicts)))
        return min(pool, key=lambda i: self.prefix_robustness(i))

    def prefix_robustness(self, i: int) -> float:
        """Exact robustness of clause ``i`` on the samples so far, as if the trace ended now."""
        trace = {ch: np.asarray(v, float) for ch, v in self.samples.items()}
        return float(robustness(self.parts[i], trace))

    def trace_robustness(self) -> tuple[float, dict[str, float]]:
        trace = {ch: np.asarray(v, float) for ch, v in self.samples.items()}
        whole = float(robustness(self.formula, trace))
        return whole, {lab: float(robustness(p, trace)) for lab, p in zip(self.labels, self.parts)}


def run(plan: Plan, env: Env, executors: Mapping[str, Executor] | None = None, *,
        config: RunConfig | None = None, recall: RecallHandler | None = None,
        switches: Mapping[int, SwitchRule] | None = None, seed: int | None = None,
        reset: bool = True, substitute: str | None = "mpc") -> Episode:
    """Execute ``plan`` in ``env`` until every subtask completes or a recall goes unanswered.

    Args:
        plan: the compiled plan.
        env: the environment (:class:`Env`); its ``observe()`` poses are re-read every step.
        executors: name -> executor; default ``{"mpc": MpcExecutor(dt=plan.dt)}``.
        config: loop settings (history length and file, step budget, threshold, ...);
            default ``RunConfig()``.
        recall: the recall handler (a later issue supplies System 2's); without one a violation
            or timeout ends the episode as failed with its feedback.
        switches: subtask index -> :class:`SwitchRule` (primary, fallback, trigger, hand-back).
        seed: passed to ``env.reset``.
        reset: reset the environment first (False: continue from its current state).
        substitute: executor used for a subtask whose named executor (``subtask.executor``) is
            not in ``executors`` -- ``"mpc"`` makes MPC-only runs of plans that name a policy;
            None raises instead.

    Returns:
        the :class:`Episode`.

    Raises:
        RuntimeLoopError: an executor is missing, ``on_satisfied="replan"`` without a handler.
        OutputExistsError: ``config.history_path`` exists and ``config.overwrite`` is false.
    """
    if not isinstance(plan, Plan):
        raise RuntimeLoopError(
            f"run expects a compiled Plan (compile_plan), got {type(plan).__name__}"
        )
    config = RunConfig() if config is None else config
    if not isinstance(config, RunConfig):
        raise RuntimeLoopError(f"config must be a RunConfig, got {type(config).__name__}")
    if config.on_satisfied == "replan" and recall is None:
        raise RuntimeLoopError(
            "RunConfig.on_satisfied='replan' hands each completed subtask to the recall "
            "handler, but none was given; pass recall=... or use on_satisfied='next'"
        )
    if executors is None:
        from stepstl.runtime.executors import MpcExecutor

        executors = {"mpc": MpcExecutor(dt=plan.dt)}
    switches = dict(switches or {})

    def executor(name: str) -> tuple[str, Executor]:
        if name in executors:
            return name, executors[name]
        if substitute is not None and substitute in executors:
            log.info("no executor %r given; %r runs the subtask", name, substitute)
            return substitute, executors[substitute]
        raise RuntimeLoopError(
            f"no executor named {name!r}; executors given: {one_of(executors)}"
            + ("" if substitute is None else f" (substitute {substitute!r} missing too)")
        )

    history = HistoryLog(config.history_length, config.history_path, overwrite=config.overwrite)
    events: list[Event] = []
    outcomes: list[SubtaskOutcome] = []
    act_times: list[float] = []
    feedback: Feedback | None = None
    status = EpisodeStatus.SUCCEEDED
    failures = completions = 0  # recalls so far, by kind
    t = 0
    try:
        if reset:
            env.reset(seed=seed)
        i = 0
        while i < len(plan.subtasks):
            sub = plan.subtasks[i]
            active = _Active(sub, t, config.recall_threshold)
            rule = switches.get(i)
            switcher = Switcher(rule) if rule is not None else None
            name, ex = executor(rule.primary if rule is not None else sub.executor)
            ex.start(sub, active.formula, {})
            used = [name]
            pending = [Event(EventKind.START, t, i, f"start {sub.skill}: {sub.description}",
                             {"named": sub.executor, "executor": name,
                              "formula": str(active.formula)})]
            k = 0
            next_index: int | None = None
            while True:
                scene = env.observe()
                state = env.robot_state()
                z = {ch: float(v) for ch, v in sub.signals(state, scene).items()}
                active.update(z)
                ended: SubtaskStatus | None = None
                fb: Feedback | None = None
                bad = active.violated()
                if bad is not None:
                    ended = SubtaskStatus.VIOLATED
                    fb = _feedback(Reason.VIOLATION, active, bad, config, t, k, z, state, scene)
                    pending.append(Event(EventKind.VIOLATION, t, i, fb.text(),
                                         {"label": fb.label, "margin": fb.margin}))
                elif active.complete(config.completion):
                    ended = SubtaskStatus.COMPLETED
                    pending.append(Event(EventKind.COMPLETION, t, i,
                                         f"completed {sub.description}",
                                         {"robustness": active.trace_robustness()[0]}))
                elif k + 1 >= config.max_steps:
                    ended = SubtaskStatus.TIMED_OUT
                    fb = _feedback(Reason.TIMEOUT, active, active.least_robust_open(), config, t,
                                   k, z, state, scene)
                    pending.append(Event(EventKind.TIMEOUT, t, i, fb.text(),
                                         {"label": fb.label, "margin": fb.margin}))
                elif switcher is not None:
                    new, why = switcher.update(z)
                    if why is not None:
                        pending.append(Event(EventKind.SWITCH, t, i, f"{name} -> {new} ({why})",
                                             {"from": name, "to": new, "why": why}))
                        name, ex = executor(new)
                        # the new executor records the current sample itself when it acts
                        past = {ch: np.asarray(v[:-1], float)
                                for ch, v in active.samples.items()}
                        ex.start(sub, active.formula, past)
                        if name not in used:
                            used.append(name)
                new_plan: Plan | None = None
                if ended is not None and (fb is not None or config.on_satisfied == "replan"):
                    if fb is None:
                        fb = _feedback(Reason.COMPLETED, active, None, config, t, k, z, state,
                                       scene)
                        completions += 1
                    else:
                        failures += 1  # completions do not use up the recall budget
                    pending.append(Event(EventKind.RECALL, t, i, fb.text(),
                                         {"reason": fb.reason.value}))
                    answered = fb.reason is Reason.COMPLETED or failures <= config.max_recalls
                    if recall is not None and answered:
                        now = _record(t, plan.dt, i, k, sub, name, scene, state, z, active,
                                      pending)
                        context = history.tail(config.history_length - 1) + (now,)
                        new_plan = _ask(recall, Recall(fb, plan, context, failures + completions))
                    if new_plan is not None:
                        pending.append(Event(
                            EventKind.REPLAN, t, i,
                            f"continuing with a new plan of {len(new_plan.subtasks)} subtasks",
                            {"subtasks": [f"{s.skill}: {s.description}"
                                          for s in new_plan.subtasks],
                             "formulas": [str(s.formula) for s in new_plan.subtasks],
                             # a planner-backed handler says what it changed and why
                             "revisions": list(getattr(recall, "last_revisions", []))}))
                history.append(_record(t, plan.dt, i, k, sub, name, scene, state, z, active,
                                       pending))
                events.extend(pending)
                pending = []
                if ended is not None:
                    whole, per = active.trace_robustness()
                    outcomes.append(SubtaskOutcome(i, sub.skill, sub.description, ended,
                                                   active.start, t, tuple(used), whole, per,
                                                   active.whole_verdict))
                    log.info("subtask %d %s at step %d (rho %.4g)", i, ended.value, t, whole)
                    if new_plan is not None:
                        plan = new_plan
                        next_index = 0
                    elif ended is SubtaskStatus.COMPLETED:
                        next_index = i + 1
                    else:
                        feedback = fb
                        status = EpisodeStatus.FAILED
                    break
                t0 = time.perf_counter()
                action = np.asarray(ex.act(scene, state, sub, k), dtype=np.float64)
                act_times.append(time.perf_counter() - t0)
                env.step(action)
                t += 1
                k += 1
            if next_index is None:
                break
            i = next_index
    finally:
        history.close()
    return Episode(status, tuple(outcomes), tuple(events), history.records, feedback, t,
                   tuple(act_times), history.path, plan)


def _ask(handler: RecallHandler, context: Recall) -> Plan | None:
    answer = handler(context)
    if answer is not None and not isinstance(answer, Plan):
        raise RuntimeLoopError(
            f"a recall handler must return a Plan (compile_plan) or None, got "
            f"{type(answer).__name__}"
        )
    return answer


def _feedback(reason: Reason, active: _Active, idx: int | None, config: RunConfig, t: int,
              k: int, z: Mapping[str, float], state: RobotState, scene: Scene) -> Feedback:
    sub = active.subtask
    if idx is None:
        v = active.whole_verdict
        clause, label = None, None
        margin = float(robustness(active.formula, {ch: np.asarray(x, float)
                                                   for ch, x in active.samples.items()}))
    else:
        v = active.verdicts[idx]
        clause, label = sub.clauses[idx], active.labels[idx]
        margin = active.prefix_robustness(idx)
    return Feedback(reason=reason, subtask=sub.index, description=sub.description,
                    constraint=clause, label=label, rho_lo=v.rho_lo, rho_hi=v.rho_hi,
                    margin=margin, threshold=config.recall_threshold, step=t, local_step=k,
                    signals=z, robot=robot_summary(state), scene=scene)


def _record(t: int, dt: float, i: int, k: int, sub: PlanSubtask, executor: str, scene: Scene,
            state: RobotState, z: Mapping[str, float], active: _Active,
            events: list[Event]) -> HistoryRecord:
    return HistoryRecord(step=t, time=t * dt, subtask=i, local_step=k,
                         description=sub.description, executor=executor,
                         observation=observation_summary(scene), robot=robot_summary(state),
                         signals=z, robustness=active.robustness(), events=tuple(events))
