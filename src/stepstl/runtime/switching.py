"""Executor switching derived from the plan: a learned policy monitored by STL, with MPC as the
safety fallback (the seed's RQ2 mechanism).

For a subtask whose executor is the policy, :func:`plan_switching` turns every safety clause
(``avoid``, ``safe_height``, ``max_height``: invariants ``G(mu >= 0)`` whose margin is a
distance in metres) into a trigger of one :class:`~stepstl.runtime.executors.SwitchRule`:

- when a trigger channel's margin drops below ``SwitchConfig.threshold`` (m), the subtask is
  reassigned to MPC (:class:`RecoveryMpc`), which plans the subtask's safety clauses as they are
  and, as its goal, the pre-grasp region ``F(pregrasp.<object> >= 0)``: the end effector within
  ``pregrasp_radius`` of the pose ``pregrasp_height`` above the object (a channel added to the
  subtask; no clause reads it, so the monitored formula is unchanged);
- when the pre-grasp channel is >= 0, the policy resumes for the contact-rich part;
- hysteresis: after a hand-back the triggers re-arm only once the least margin is back above
  ``threshold + hysteresis``.

Every switch is a history event (kind ``switch``) with the clause, the channel, its margin and
the step (:meth:`stepstl.runtime.executors.Switcher.detail`).
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from stepstl.compiler.plan import SUBTASK, Clause, Plan, PlanSubtask
from stepstl.errors import RuntimeLoopError
from stepstl.predicates.library import instance
from stepstl.runtime.executors import Executor, SwitchRule
from stepstl.stl.ast import Always, And, Eventually, Formula, Predicate
from stepstl.world.scene import Scene
from stepstl.world.state import RobotState

log = logging.getLogger(__name__)

#: Clause kinds that become switch triggers: invariants whose margin is a distance, m.
SAFETY_KINDS = ("avoid", "safe_height", "max_height")
PREGRASP = "pregrasp"


@dataclass(frozen=True)
class SwitchConfig:
    """Settings of the plan-derived switching.

    Attributes:
        primary: executor name of the learned policy.
        fallback: executor name of the MPC that takes over.
        threshold: a safety clause's margin (m) below which MPC takes over.
        hysteresis: extra margin (m) the triggers need to re-arm after a hand-back.
        pregrasp_height: height of the pre-grasp pose above the object's centre, m (the
            demonstrations' approach height: 0.11 m over a cube in the chest is the expert's
            0.16 m transit height).
        pregrasp_radius: radius of the pre-grasp region, m.
    """

    primary: str = "policy"
    fallback: str = "mpc"
    threshold: float = 0.025
    hysteresis: float = 0.01
    pregrasp_height: float = 0.11
    pregrasp_radius: float = 0.025

    def __post_init__(self) -> None:
        for name in ("threshold", "hysteresis", "pregrasp_height", "pregrasp_radius"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                    or (name != "pregrasp_height" and v < 0):
                raise RuntimeLoopError(f"SwitchConfig.{name} must be a finite number >= 0 "
                                       f"(metres), got {v!r}")
        if self.primary == self.fallback:
            raise RuntimeLoopError(f"SwitchConfig: primary and fallback are both "
                                   f"{self.primary!r}; name two executors")


def is_policy(executor: str, primary: str = "policy") -> bool:
    """``primary`` itself or a checkpoint bound to a skill (``"policy:pick"``)."""
    return executor == primary or executor.startswith(primary + ":")


def bind_policies(plan: Plan, skills, primary: str = "policy") -> Plan:
    """``plan`` with each subtask that names ``primary`` and whose skill is in ``skills``
    renamed to ``"<primary>:<skill>"`` (the executor a checkpoint for that skill runs as);
    subtasks of other skills keep ``primary`` (and fall back visibly when it is not given)."""
    skills = set(skills)
    subs = tuple(dataclasses.replace(s, executor=f"{primary}:{s.skill}")
                 if s.executor == primary and s.skill in skills else s for s in plan.subtasks)
    return dataclasses.replace(plan, subtasks=subs)


def pregrasp_channel(obj: str) -> str:
    """The hand-back channel of a pick of ``obj``."""
    return f"{PREGRASP}.{obj}"


def _target(sub: PlanSubtask) -> str | None:
    obj = sub.params.get("object")
    return obj if isinstance(obj, str) else None


def triggers(sub: PlanSubtask) -> tuple[str, ...]:
    """Channels of the subtask's safety clauses (:data:`SAFETY_KINDS`), in clause order."""
    out: dict[str, None] = {}
    for c in sub.clauses:
        if c.kind in SAFETY_KINDS:
            out.update(dict.fromkeys(sorted(c.formula.signals())))
    return tuple(out)


def with_pregrasp(sub: PlanSubtask, config: SwitchConfig) -> PlanSubtask:
    """``sub`` with the pre-grasp channel added (when it names an object to pick); its clauses,
    and so its formula, are unchanged."""
    obj = _target(sub)
    if obj is None or not is_policy(sub.executor, config.primary) or not triggers(sub):
        return sub
    channels = dict(sub.channels)
    channels[pregrasp_channel(obj)] = instance(
        "at_offset", subject="end_effector", reference=obj,
        offset=(0.0, 0.0, config.pregrasp_height), tolerance=config.pregrasp_radius,
        planar=False)
    return dataclasses.replace(sub, channels=channels)


def plan_switching(plan: Plan, config: SwitchConfig | None = None
                   ) -> tuple[Plan, Callable[[PlanSubtask], SwitchRule | None]]:
    """The plan with pre-grasp channels on its policy subtasks, and the ``switches`` function
    for :func:`stepstl.runtime.run` that derives each subtask's rule.

    A subtask gets a rule when its executor is ``config.primary`` (or a skill's checkpoint,
    ``"policy:<skill>"``, see :func:`bind_policies`) and it has at least one safety clause; a subtask without the pre-grasp channel (a replanned one) keeps the policy
    until a trigger fires and MPC then finishes it (no hand-back).
    """
    config = config or SwitchConfig()
    subs = tuple(with_pregrasp(s, config) for s in plan.subtasks)
    new = dataclasses.replace(plan, subtasks=subs)
    return new, lambda sub: switch_rule(sub, config)


def switch_rule(sub: PlanSubtask, config: SwitchConfig) -> SwitchRule | None:
    """The rule of one subtask (see :func:`plan_switching`), or None."""
    trig = triggers(sub)
    if not is_policy(sub.executor, config.primary) or not trig:
        return None
    obj = _target(sub)
    back = pregrasp_channel(obj) if obj is not None else None
    if back is not None and back not in sub.channels:
        log.info("subtask %d has no %s channel: MPC keeps it after a switch", sub.index, back)
        back = None
    return SwitchRule(primary=sub.executor, fallback=config.fallback, trigger=trig,
                      below=config.threshold, hand_back=back, reached=0.0,
                      rearm=config.hysteresis)


def recovery_subtask(sub: PlanSubtask, formula: Formula) -> tuple[PlanSubtask, Formula]:
    """What :class:`RecoveryMpc` plans for a policy subtask that MPC took over: the pre-grasp
    goal ``F[0,T](pregrasp.<object> >= 0)`` and the subtask's guards and safety clauses as
    given (``formula`` is the subtask's formula on its own clock, one conjunct per clause)."""
    obj = _target(sub)
    name = pregrasp_channel(obj) if obj is not None else None
    parts = formula.args if len(sub.clauses) > 1 and isinstance(formula, And) else (formula,)
    if name is None or name not in sub.channels or len(parts) != len(sub.clauses):
        return sub, formula
    goal = Eventually(Predicate(((name, 1.0),), ">=", 0.0), 0, max(1, sub.window.hi))
    kept = [(c, p) for c, p in zip(sub.clauses, parts)
            if c.kind == "guard" or c.kind in SAFETY_KINDS or c.kind == "speed_limit"]
    clauses = (Clause("goal", goal, SUBTASK, "switching", "reach the pre-grasp pose",
                      "skill", f"eventually within {sub.window.hi_s:g} s: the tool point "
                      f"within the pre-grasp region of {obj}"),
               *(c for c, _ in kept))
    rec = dataclasses.replace(sub, clauses=clauses, executor="mpc")
    parts_new = [goal, *(p for _, p in kept)]
    return rec, parts_new[0] if len(parts_new) == 1 else And(tuple(parts_new))


def emphasized(sub: PlanSubtask, formula: Formula, weight: float, margin: float) -> Formula:
    """``formula`` (one conjunct per clause of ``sub``) with every safety clause
    ``G(mu >= c)`` planned as ``G(weight * mu >= weight * (c + margin))``.

    Same satisfaction set (tightened by ``margin``, m), but the clause's robustness is scaled so
    that the max-min objective of STL-MPC is not masked by a goal that is still far away: the
    conjunction's robustness is the least of its parts, and while the goal is 0.3 m off, a
    keep-out crossed by 5 cm does not change it, so an unscaled plan runs straight through the
    keep-out (seen on ``chest_obstacle``: the plan's own prediction crossed it by 5.7 cm).
    """
    parts = formula.args if len(sub.clauses) > 1 and isinstance(formula, And) else (formula,)
    if len(parts) != len(sub.clauses) or weight == 1.0 and margin == 0.0:
        return formula
    out = []
    for c, p in zip(sub.clauses, parts):
        if c.kind in SAFETY_KINDS and isinstance(p, Always) and isinstance(p.arg, Predicate):
            pred = p.arg
            shift = margin if pred.op in (">=", ">") else -margin
            p = Always(Predicate(tuple((n, k * weight) for n, k in pred.terms), pred.op,
                                 (pred.threshold + shift) * weight), p.lo, p.hi)
        out.append(p)
    return out[0] if len(out) == 1 else And(tuple(out))


class EmphasizedMpc:
    """An MPC executor that plans every subtask with :func:`emphasized` safety clauses (the
    monitor still checks the formula as compiled)."""

    def __init__(self, inner: Executor, weight: float = 20.0, margin: float = 0.01) -> None:
        self.inner, self.weight, self.margin = inner, float(weight), float(margin)

    def start(self, subtask: PlanSubtask, formula: Formula,
              past: Mapping[str, np.ndarray]) -> None:
        self.inner.start(subtask, emphasized(subtask, formula, self.weight, self.margin), past)

    def act(self, scene: Scene, state: RobotState, subtask: PlanSubtask,
            step: int) -> np.ndarray:
        return self.inner.act(scene, state, subtask, step)

    def __getattr__(self, name: str):
        return getattr(self.inner, name)


class RecoveryMpc:
    """The fallback executor of plan-derived switching, wrapping an MPC executor.

    For a policy subtask (one with the pre-grasp channel) it plans :func:`recovery_subtask`:
    reach the pre-grasp region with the safety clauses enforced (:func:`emphasized`). Any other subtask it runs as
    the wrapped executor would (plain MPC), so one instance can serve a whole plan.
    """

    def __init__(self, inner: Executor, primary: str = "policy", weight: float = 20.0,
                 margin: float = 0.01) -> None:
        self.inner, self.primary = inner, primary
        self.weight, self.margin = float(weight), float(margin)
        self._active: PlanSubtask | None = None

    def start(self, subtask: PlanSubtask, formula: Formula,
              past: Mapping[str, np.ndarray]) -> None:
        if is_policy(subtask.executor, self.primary):
            rec, phi = recovery_subtask(subtask, formula)
            if rec is not subtask:  # the pre-grasp recovery: its far goal would mask safety
                phi = emphasized(rec, phi, self.weight, self.margin)
        else:
            rec, phi = subtask, formula
        self._active = rec
        self.inner.start(rec, phi, past)

    def act(self, scene: Scene, state: RobotState, subtask: PlanSubtask,
            step: int) -> np.ndarray:
        if self._active is None:
            raise RuntimeLoopError("RecoveryMpc.act called before start(); the loop starts it")
        return self.inner.act(scene, state, self._active, step)

    def __getattr__(self, name: str):
        return getattr(self.inner, name)


def clause_of(sub: PlanSubtask, channel: str) -> str | None:
    """The label (``"<index>.<kind>"``) of the first clause that reads ``channel``."""
    for i, c in enumerate(sub.clauses):
        if channel in c.formula.signals():
            return f"{i}.{c.kind}"
    return None
