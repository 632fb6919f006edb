"""The System 1 closed loop: execute a compiled plan, monitor it, log it, recall on failure.

:func:`run` builds an :class:`EpisodeRunner`, which owns the plan cursor, the history and the
whole-task :class:`~stepstl.runtime.invariants.Supervisor` s; the active subtask is an
:class:`ActiveSubtask`, which owns its clause monitors, its executor and its switching state.
One control step (:meth:`EpisodeRunner.step`), each phase a short method (DESIGN.md,
"Data flow")::

    observe   scene = env.observe(); state = env.robot_state(); z_t = subtask.signals(...)
    monitor   the clause monitors (robust satisfaction intervals) and every supervisor
    decide    violation (a supervisor's check, then a clause, below the threshold) -> recall
              completion (RunConfig.completion) -> next subtask / recall to replan / settle
              timeout (RunConfig.max_steps)     -> recall with Feedback
              switch (SwitchRule trigger / hand-back) -> the other executor starts
    record    history.append(record)              flushed to JSON Lines
    act       action = executor.act(scene, state, subtask, k)
    step      env.step(action)

After the last subtask the settle phase holds the arm still until every object is at rest
(``RunConfig.settle_speed``), the supervisors still checking: finished goals are judged on the
settled state, and only then is the task done. ``stop()`` (a Ctrl-C handler's flag) ends the
episode at the next step as :attr:`EpisodeStatus.INTERRUPTED`.

Plug-ins: an executor is a name in ``executors``; a switch rule comes per subtask index or from
a function of the subtask (rules derived from the plan); a whole-task monitor (finished goals,
objects not to disturb, a cost-based baseline) is a :class:`Supervisor` in ``supervisors``.

Time anchors: a subtask that becomes active at task step ``s`` is monitored and optimized with
``subtask.formula_at(s)``, which shifts its task-anchored windows onto its own clock. A
completed subtask hands over at the same step: the next subtask's first sample is the
observation that completed the previous one.

The clauses attached to the active subtask (its goal, its local constraints and the global ones
the compiler copied into it) are monitored with it; clauses of other subtasks are not, but a
completed subtask's goal is kept by :class:`~stepstl.runtime.invariants.KeptGoals`.
"""

from __future__ import annotations

import dataclasses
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
from stepstl.runtime.invariants import (
    Check,
    KeptGoals,
    ObjectMotion,
    Observation,
    Supervisor,
    Undisturbed,
)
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

    SUCCEEDED = "succeeded"  # every subtask completed and the settled world keeps every goal
    FAILED = "failed"        # a recall went unanswered (no handler, handler gave up, limit)
    INTERRUPTED = "interrupted"  # stopped on request (Ctrl-C, SIGTERM) before it ended


class SubtaskStatus(str, Enum):
    """How one activation of a subtask ended."""

    COMPLETED = "completed"
    VIOLATED = "violated"
    TIMED_OUT = "timed_out"
    INTERRUPTED = "interrupted"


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


#: Executor switching: per subtask index of the plan being executed, or derived from the subtask.
Switches = Mapping[int, SwitchRule] | Callable[[PlanSubtask], "SwitchRule | None"]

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
        feedback: the feedback of the recall that ended a failed episode (None on success or
            interruption).
        steps: control steps executed (actions sent to the environment).
        act_times_s: wall time of every executor call, seconds.
        history_path: the JSON Lines file, or None.
        plan: the plan executed last (after replanning, the handler's).
        settle_steps: steps of the settle phase after the last subtask completed.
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
    settle_steps: int = 0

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


def default_supervisors(config: RunConfig) -> list[Supervisor]:
    """The whole-task monitors ``config`` asks for: :class:`KeptGoals`, :class:`Undisturbed`."""
    out: list[Supervisor] = []
    if config.keep_goals:
        out.append(KeptGoals(config.settle_speed))
    if config.undisturbed:
        out.append(Undisturbed(config.disturb_threshold, config.settle_speed))
    return out


class ActiveSubtask:
    """One activation of a subtask: its clause monitors, recorded samples, executor, switching.

    Args:
        subtask: the subtask.
        start: task step of its first sample (task-anchored windows shift by it).
        threshold: the recall threshold (m).
        executor: ``(name, executor)`` that starts it.
        switcher: its switching state machine, or None.
    """

    def __init__(self, subtask: PlanSubtask, start: int, threshold: float,
                 executor: tuple[str, Executor], switcher: Switcher | None = None) -> None:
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
        self.name, self.executor = executor
        self.switcher = switcher
        self.used = [self.name]
        self.k = 0  # steps since the subtask started
        self.executor.start(subtask, self.formula, {})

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

    def complete(self, mode: str, z: Mapping[str, float] | None = None) -> bool:
        if mode == "reached" and self.goals and z is not None:
            from stepstl.compiler.cost import atemporal

            for i in self.goals:
                body = atemporal(self.parts[i])
                names = sorted(body.signals())
                if not names or float(robustness(body, {n: np.asarray([z[n]], float)
                                                       for n in names})) <= 0.0:
                    return False
            return True
        if mode == "formula" or not self.goals:
            return self.whole_verdict.status is Status.SATISFIED
        return all(self.verdicts[i].status is Status.SATISFIED for i in self.goals)

    def least_robust_open(self) -> int:
        """The clause a timeout blames: an unmet goal first, else the least robust open one."""
        open_ = [i for i, v in enumerate(self.verdicts) if v.status is not Status.SATISFIED]
        goals = [i for i in open_ if i in self.goals]
        pool = goals or open_ or list(range(len(self.verdicts)))
        return min(pool, key=lambda i: self.prefix_robustness(i))

    def trace(self, drop_last: bool = False) -> dict[str, np.ndarray]:
        """The samples recorded so far, ``{channel: (P,)}``."""
        end = -1 if drop_last else None
        return {ch: np.asarray(v[:end], float) for ch, v in self.samples.items()}

    def prefix_robustness(self, i: int) -> float:
        """Exact robustness of clause ``i`` on the samples so far, as if the trace ended now."""
        return float(robustness(self.parts[i], self.trace()))

    def trace_robustness(self) -> tuple[float, dict[str, float]]:
        trace = self.trace()
        whole = float(robustness(self.formula, trace))
        return whole, {lab: float(robustness(p, trace)) for lab, p in zip(self.labels, self.parts)}

    def switch(self, z: Mapping[str, float], step: int,
               resolve: Callable[[str], tuple[str, Executor]]) -> Event | None:
        """Consult the switching rule; on a switch the new executor starts with the samples
        recorded before this one (it records the current sample itself when it acts)."""
        if self.switcher is None:
            return None
        new, why = self.switcher.update(z)
        if why is None:
            return None
        channel, margin = self.switcher.blame
        label = next((lab for lab, c in zip(self.labels, self.subtask.clauses)
                      if channel in c.formula.signals()), None)
        i = self.labels.index(label) if label is not None else None
        rho = None if i is None or not self.verdicts else [self.verdicts[i].rho_lo,
                                                           self.verdicts[i].rho_hi]
        what = f"{label or channel} at {margin:+.4f}" if why == "trigger" \
            else f"{channel} reached ({margin:+.4f})"
        event = Event(EventKind.SWITCH, step, self.subtask.index,
                      f"{self.name} -> {new} ({why}: {what})",
                      {"from": self.name, "to": new, "why": why, "channel": channel,
                       "margin": margin, "clause": label, "clause_rho": rho,
                       "local_step": self.k})
        self.name, self.executor = resolve(new)
        if self.name != new:
            event = dataclasses.replace(event, detail=f"{event.detail}; {new!r} was not given, "
                                        f"{self.name!r} runs instead",
                                        data={**event.data, "substitute": self.name})
        self.executor.start(self.subtask, self.formula, self.trace(drop_last=True))
        if self.name not in self.used:
            self.used.append(self.name)
        return event

    def act(self, scene: Scene, state: RobotState) -> np.ndarray:
        return np.asarray(self.executor.act(scene, state, self.subtask, self.k), dtype=np.float64)

    def outcome(self, status: SubtaskStatus, end: int) -> SubtaskOutcome:
        whole, per = self.trace_robustness()
        s = self.subtask
        return SubtaskOutcome(s.index, s.skill, s.description, status, self.start, end,
                              tuple(self.used), whole, per, self.whole_verdict)


@dataclass(frozen=True)
class _Sample:
    """What the observe phase saw at one step."""

    scene: Scene
    state: RobotState
    z: Mapping[str, float]
    obs: Observation


@dataclass(frozen=True)
class _Ending:
    """What the decide phase concluded: the subtask's end, and the feedback a recall carries."""

    status: SubtaskStatus
    feedback: Feedback | None = None


class EpisodeRunner:
    """One episode: the plan cursor, the history, the supervisors and the active subtask.

    Arguments as for :func:`run`. :meth:`run` executes it; :meth:`step` is one control step.
    """

    HOLD = "hold"  # the executor name recorded during the settle phase

    def __init__(self, plan: Plan, env: Env, executors: Mapping[str, Executor], *,
                 config: RunConfig, recall: RecallHandler | None = None,
                 switches: Switches | None = None,
                 supervisors: list[Supervisor] | None = None,
                 substitute: str | None = "mpc", stop: Callable[[], bool] | None = None) -> None:
        self.plan, self.env, self.executors, self.config = plan, env, executors, config
        self.handler, self.switches, self.substitute, self.stop = recall, switches, substitute, stop
        self.supervisors = default_supervisors(config) if supervisors is None else supervisors
        self.length = config.history_records(plan.dt)
        self.history = HistoryLog(self.length, config.history_path, overwrite=config.overwrite)
        self.motion = ObjectMotion(config.steps(config.settle_window, plan.dt), plan.dt)
        self.events: list[Event] = []
        self.pending: list[Event] = []
        self.outcomes: list[SubtaskOutcome] = []
        self.act_times: list[float] = []
        self.feedback: Feedback | None = None
        self.status: EpisodeStatus | None = None  # None while running
        self.failures = self.completions = 0  # recalls so far, by kind
        self.t = 0
        self.active: ActiveSubtask | None = None
        self.settle_start: int | None = None  # task step the settle phase began, or None
        self.last_action: np.ndarray | None = None
        self.checks: list[Check] = []
        self.starting: bool | None = None  # a subtask began: tell the supervisors (replanned?)
        self._tracked = -1  # the last step the motion tracker saw
        self._completed_early = False

    # --- the episode -------------------------------------------------------------------

    def run(self, *, seed: int | None = None, reset: bool = True) -> Episode:
        """Execute the plan until it ends; the history file is closed whatever happens."""
        try:
            if reset:
                self.env.reset(seed=seed)
            self.begin(0)
            while self.status is None:
                self.step()
        finally:
            self.history.close()
        settle = 0 if self.settle_start is None else self.t - self.settle_start
        return Episode(self.status, tuple(self.outcomes), tuple(self.events),
                       self.history.records, self.feedback, self.t, tuple(self.act_times),
                       self.history.path, self.plan, settle)

    def step(self) -> None:
        """One control step: observe, monitor and decide, record, act, step the world."""
        s = self.observe()
        if self.stop is not None and self.stop():
            self.interrupt(s)
            return
        ending = self.decide_settle(s) if self.settling else self.decide(s)
        new_plan = self.recall(s, ending) if ending is not None else None
        if self.finishes(ending, new_plan):
            self.settle_at_once(s)
        self.record(s)
        if ending is not None:
            self.end_subtask(s, ending, new_plan)
        # a new subtask observes this same step again; the settle phase holds still at once
        if self.status is None and (ending is None or self.settling):
            self.step_world(self.act(s))

    @property
    def settling(self) -> bool:
        return self.settle_start is not None

    def finishes(self, ending: _Ending | None, new_plan: Plan | None) -> bool:
        """Whether this step completes the plan's last subtask (the settle phase begins)."""
        return (ending is not None and ending.status is SubtaskStatus.COMPLETED
                and not self.settling and new_plan is None
                and self.active.subtask.index + 1 == len(self.plan.subtasks))

    # --- phases --------------------------------------------------------------------------

    def begin(self, index: int, *, replanned: bool = False) -> None:
        """Make subtask ``index`` of the plan active; the supervisors hear of it with its first
        observation."""
        sub = self.plan.subtasks[index]
        rule = self.switch_rule(index, sub)
        switcher = Switcher(rule) if rule is not None else None
        wanted = rule.primary if rule is not None else sub.executor
        named = self.resolve(wanted)
        self.active = ActiveSubtask(sub, self.t, self.config.recall_threshold, named, switcher)
        self.starting = replanned
        self.pending.append(Event(EventKind.START, self.t, index,
                                  f"start {sub.skill}: {sub.description}",
                                  {"named": sub.executor, "executor": named[0],
                                   "formula": str(self.active.formula)}))
        if named[0] != wanted:
            self.fallback_notice(index, wanted, named[0])

    def fallback_notice(self, index: int, wanted: str, used: str) -> None:
        """A named executor is missing and the substitute runs: say so, in the log and the
        history, never silently."""
        text = (f"subtask {index} names executor {wanted!r}, which was not given; {used!r} "
                f"runs it instead")
        log.info("%s", text)
        self.pending.append(Event(EventKind.FALLBACK, self.t, index, text,
                                  {"named": wanted, "executor": used}))

    def observe(self) -> _Sample:
        """Read the world; the active subtask's monitors and the supervisors take the sample."""
        scene = self.env.observe()
        state = self.env.robot_state()
        if self._tracked != self.t:  # a handover observes the same step twice
            self.motion.update(scene, state.held)
            self._tracked = self.t
        a = self.active
        z = {ch: float(v) for ch, v in a.subtask.signals(state, scene).items()}
        obs = Observation(self.t, a.k, a.subtask, scene, state, self.motion, self.settling)
        if self.starting is not None:
            for sup in self.supervisors:
                sup.start(self.plan, a.subtask, obs, replanned=self.starting)
            self.starting = None
        if not self.settling:
            a.update(z)
        self.checks = [c for sup in self.supervisors for c in sup.check(obs)]
        return _Sample(scene, state, z, obs)

    def decide(self, s: _Sample) -> _Ending | None:
        """Violation (a supervisor's check first), completion, timeout, or a switch."""
        a, cfg = self.active, self.config
        broken = self.broken()
        bad = a.violated()
        if broken is not None:
            fb = self.invariant_feedback(broken, s)
            self.note(EventKind.VIOLATION, fb.text(), {"label": fb.label, "margin": fb.margin,
                                                       "invariant": True})
            return _Ending(SubtaskStatus.VIOLATED, fb)
        if bad is not None and cfg.clause_recall:
            fb = self.clause_feedback(Reason.VIOLATION, bad, s)
            self.note(EventKind.VIOLATION, fb.text(), {"label": fb.label, "margin": fb.margin})
            return _Ending(SubtaskStatus.VIOLATED, fb)
        if a.complete(cfg.completion, s.z):
            self.note(EventKind.COMPLETION, f"completed {a.subtask.description}",
                      {"robustness": a.trace_robustness()[0]})
            return _Ending(SubtaskStatus.COMPLETED)
        if a.k + 1 >= cfg.max_steps:
            fb = self.clause_feedback(Reason.TIMEOUT, a.least_robust_open(), s)
            self.note(EventKind.TIMEOUT, fb.text(), {"label": fb.label, "margin": fb.margin})
            return _Ending(SubtaskStatus.TIMED_OUT, fb)
        event = a.switch(s.z, self.t, self.resolve)
        if event is not None:
            self.pending.append(event)
        return None

    def decide_settle(self, s: _Sample) -> _Ending | None:
        """The settle phase: an invariant broken, every object at rest, or out of time."""
        broken = self.broken()
        a = self.active
        if broken is not None:
            fb = self.invariant_feedback(broken, s)
            self.note(EventKind.VIOLATION, fb.text(), {"label": fb.label, "margin": fb.margin,
                                                       "invariant": True})
            return _Ending(SubtaskStatus.VIOLATED, fb)
        moving = self.moving()
        waited = self.t - self.settle_start
        if not moving:
            self.settled(waited)
            return None
        limit = self.config.steps(self.config.settle_timeout, self.plan.dt)
        if waited < limit:
            return None
        fast = max(moving.values())
        margin = self.config.settle_speed - fast
        fb = Feedback(reason=Reason.TIMEOUT, subtask=a.subtask.index,
                      description=a.subtask.description, constraint=None, label="settle",
                      rho_lo=margin, rho_hi=margin, margin=margin,
                      threshold=self.config.recall_threshold, step=self.t, local_step=a.k,
                      signals=s.z, robot=robot_summary(s.state), scene=s.scene)
        self.note(EventKind.TIMEOUT,
                  f"{', '.join(sorted(moving))} still moving ({fast:.3g} m/s) "
                  f"{self.config.settle_timeout:g} s after the last subtask completed",
                  {"label": "settle", "margin": margin, "moving": sorted(moving)})
        return _Ending(SubtaskStatus.TIMED_OUT, fb)

    def moving(self) -> dict[str, float]:
        """``{entity: speed}`` of every entity not yet at rest (or not yet watched for a whole
        window since it was let go)."""
        return {n: self.motion.speed(n) for n in self.motion.names()
                if not self.motion.at_rest(n, self.config.settle_speed)}

    def settled(self, waited: int) -> None:
        self.note(EventKind.SETTLED, f"every object at rest after {waited} steps; the finished "
                  "goals hold on the settled state",
                  {"steps": waited, "checks": {c.label: c.margin for c in self.checks}})
        self.status = EpisodeStatus.SUCCEEDED

    def settle_at_once(self, s: _Sample) -> None:
        """The last subtask completes on this sample: when the world is already at rest and
        every invariant (its own goal now kept too) holds, the task is done at this step."""
        for sup in self.supervisors:
            sup.complete(self.active.subtask, s.obs)
        self._completed_early = True
        if self.config.settle_timeout == 0:
            self.note(EventKind.SETTLED, "no settle phase (RunConfig.settle_timeout = 0)",
                      {"steps": 0, "checks": {}})
            self.status = EpisodeStatus.SUCCEEDED
            return
        obs = dataclasses.replace(s.obs, settling=True)
        checks = [c for sup in self.supervisors for c in sup.check(obs)]
        if not self.moving() and all(c.margin >= self.config.recall_threshold for c in checks):
            self.checks = checks
            self.settled(0)

    def recall(self, s: _Sample, ending: _Ending) -> Plan | None:
        """Hand a failure (or, with ``on_satisfied="replan"``, a completion) to the handler."""
        fb = ending.feedback
        if fb is None and (self.config.on_satisfied != "replan" or self.settling):
            return None
        if fb is None:
            fb = self.clause_feedback(Reason.COMPLETED, None, s)
            self.completions += 1
        else:
            self.failures += 1  # completions do not use up the recall budget
        self.note(EventKind.RECALL, fb.text(), {"reason": fb.reason.value})
        answered = fb.reason is Reason.COMPLETED or self.failures <= self.config.max_recalls
        if self.handler is None or not answered:
            return None
        context = self.history.tail(self.length - 1) + (self.make_record(s),)
        new_plan = _ask(self.handler, Recall(fb, self.plan, context,
                                             self.failures + self.completions))
        if new_plan is not None:
            self.note(EventKind.REPLAN,
                      f"continuing with a new plan of {len(new_plan.subtasks)} subtasks",
                      {"subtasks": [f"{x.skill}: {x.description}" for x in new_plan.subtasks],
                       "formulas": [str(x.formula) for x in new_plan.subtasks],
                       # a planner-backed handler says what it changed and why
                       "revisions": list(getattr(self.handler, "last_revisions", []))})
        return new_plan

    def record(self, s: _Sample) -> None:
        """Append this step's record (with the events so far) to the history."""
        self.history.append(self.make_record(s))
        self.events.extend(self.pending)
        self.pending = []

    def end_subtask(self, s: _Sample, ending: _Ending, new_plan: Plan | None) -> None:
        """Move the plan cursor: the next subtask, the new plan, the settle phase, or the end."""
        a = self.active
        if not self.settling:
            self.outcomes.append(a.outcome(ending.status, self.t))
            log.info("subtask %d %s at step %d (rho %.4g)", a.subtask.index,
                     ending.status.value, self.t, self.outcomes[-1].robustness)
            if ending.status is SubtaskStatus.COMPLETED and not self._completed_early:
                for sup in self.supervisors:
                    sup.complete(a.subtask, s.obs)
        self._completed_early = False
        if new_plan is not None:
            self.plan = new_plan
            self.settle_start = None
            self.begin(0, replanned=True)
        elif ending.status is SubtaskStatus.COMPLETED:
            if a.subtask.index + 1 < len(self.plan.subtasks):
                self.begin(a.subtask.index + 1)
            elif self.status is None:
                self.settle_start = self.t  # hold still until the world is at rest
        else:
            self.feedback = ending.feedback
            self.status = EpisodeStatus.FAILED

    def act(self, s: _Sample) -> np.ndarray:
        """The executor's action (during the settle phase: hold still, gripper as it was)."""
        if self.settling:
            hold = np.zeros(5)
            hold[4] = (float(self.last_action[4]) if self.last_action is not None
                       else float(np.asarray(s.state.gripper_width)))
            return hold
        t0 = time.perf_counter()
        action = self.active.act(s.scene, s.state)
        self.act_times.append(time.perf_counter() - t0)
        self.last_action = action
        return action

    def step_world(self, action: np.ndarray) -> None:
        self.env.step(action)
        self.t += 1
        self.active.k += 1

    def interrupt(self, s: _Sample) -> None:
        """Stop on request: record what ran and end as interrupted."""
        a = self.active
        self.note(EventKind.INTERRUPTED, f"interrupted at step {self.t}", {})
        self.record(s)
        if not self.settling:
            self.outcomes.append(a.outcome(SubtaskStatus.INTERRUPTED, self.t))
        self.status = EpisodeStatus.INTERRUPTED

    # --- helpers -------------------------------------------------------------------------

    def note(self, kind: EventKind, detail: str, data: Mapping[str, Any]) -> None:
        self.pending.append(Event(kind, self.t, self.active.subtask.index, detail, data))

    def broken(self) -> Check | None:
        bad = [c for c in self.checks if c.margin < self.config.recall_threshold]
        return min(bad, key=lambda c: c.margin) if bad else None

    def resolve(self, name: str) -> tuple[str, Executor]:
        if name in self.executors:
            return name, self.executors[name]
        if self.substitute is not None and self.substitute in self.executors:
            return self.substitute, self.executors[self.substitute]
        raise RuntimeLoopError(
            f"no executor named {name!r}; executors given: {one_of(self.executors)}"
            + ("" if self.substitute is None else f" (substitute {self.substitute!r} missing too)")
        )

    def switch_rule(self, index: int, sub: PlanSubtask) -> SwitchRule | None:
        if self.switches is None:
            return None
        if callable(self.switches) and not isinstance(self.switches, Mapping):
            return self.switches(sub)
        return self.switches.get(index)

    def clause_feedback(self, reason: Reason, idx: int | None, s: _Sample) -> Feedback:
        a = self.active
        sub = a.subtask
        if idx is None:
            v = a.whole_verdict
            clause, label = None, None
            margin = float(robustness(a.formula, a.trace()))
        else:
            v = a.verdicts[idx]
            clause, label = sub.clauses[idx], a.labels[idx]
            margin = a.prefix_robustness(idx)
        return Feedback(reason=reason, subtask=sub.index, description=sub.description,
                        constraint=clause, label=label, rho_lo=v.rho_lo, rho_hi=v.rho_hi,
                        margin=margin, threshold=self.config.recall_threshold, step=self.t,
                        local_step=a.k, signals=s.z, robot=robot_summary(s.state),
                        scene=s.scene)

    def invariant_feedback(self, check: Check, s: _Sample) -> Feedback:
        sub = self.active.subtask
        return Feedback(reason=Reason.VIOLATION, subtask=sub.index, description=sub.description,
                        constraint=check.clause, label=check.label, rho_lo=check.margin,
                        rho_hi=check.margin, margin=check.margin,
                        threshold=self.config.recall_threshold, step=self.t,
                        local_step=self.active.k, signals=s.z, robot=robot_summary(s.state),
                        scene=s.scene)

    def make_record(self, s: _Sample) -> HistoryRecord:
        a = self.active
        settle = self.settling
        return HistoryRecord(
            step=self.t, time=self.t * self.plan.dt, subtask=a.subtask.index, local_step=a.k,
            description=("settle: waiting for the objects to come to rest" if settle
                         else a.subtask.description),
            executor=self.HOLD if settle else a.name,
            observation=observation_summary(s.scene), robot=robot_summary(s.state),
            signals=s.z, robustness={} if settle else a.robustness(),
            events=tuple(self.pending), invariants={c.label: c.margin for c in self.checks})


def run(plan: Plan, env: Env, executors: Mapping[str, Executor] | None = None, *,
        config: RunConfig | None = None, recall: RecallHandler | None = None,
        switches: Switches | None = None, seed: int | None = None,
        reset: bool = True, substitute: str | None = "mpc",
        supervisors: list[Supervisor] | None = None,
        stop: Callable[[], bool] | None = None) -> Episode:
    """Execute ``plan`` in ``env`` until every subtask completes and the world is at rest, or a
    recall goes unanswered, or ``stop()`` says so.

    Args:
        plan: the compiled plan.
        env: the environment (:class:`Env`); its ``observe()`` poses are re-read every step.
        executors: name -> executor; default ``{"mpc": MpcExecutor(dt=plan.dt)}``.
        config: loop settings (history length and file, step budget, threshold, settle phase,
            invariants, ...); default ``RunConfig()``.
        recall: the recall handler (a later issue supplies System 2's); without one a violation
            or timeout ends the episode as failed with its feedback.
        switches: executor switching: subtask index -> :class:`SwitchRule` (primary, fallback,
            trigger, hand-back), or a function of the :class:`PlanSubtask` returning its rule or
            None (rules derived from the plan).
        seed: passed to ``env.reset``.
        reset: reset the environment first (False: continue from its current state).
        substitute: executor used for a subtask whose named executor (``subtask.executor``) is
            not in ``executors`` -- ``"mpc"`` makes MPC-only runs of plans that name a policy,
            with a :attr:`EventKind.FALLBACK` event in the history and a log line each
            time; None raises instead.
        supervisors: the whole-task monitors (:class:`Supervisor`); default
            :func:`default_supervisors` of ``config`` (finished goals kept, objects not to
            disturb); ``[]`` for none.
        stop: polled once a step; True ends the episode as interrupted after recording the
            step (a signal handler's flag).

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
    runner = EpisodeRunner(plan, env, executors, config=config, recall=recall,
                           switches=switches, supervisors=supervisors, substitute=substitute,
                           stop=stop)
    return runner.run(seed=seed, reset=reset)


def _ask(handler: RecallHandler, context: Recall) -> Plan | None:
    answer = handler(context)
    if answer is not None and not isinstance(answer, Plan):
        raise RuntimeLoopError(
            f"a recall handler must return a Plan (compile_plan) or None, got "
            f"{type(answer).__name__}"
        )
    return answer
