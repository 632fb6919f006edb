"""The VLM-MPC-Cost baseline in the loop: cost-MPC execution, cost-threshold recall, scalar
feedback (the seed's ablation of the STL representation, with the same planner).

Pieces, each beside its STL counterpart:

- :class:`CostMpcExecutor` -- :class:`~stepstl.runtime.MpcExecutor` with the same model,
  horizon, gripper logic, speed cap and safety margin, but each solve minimizes the subtask's
  weighted cost terms (:func:`stepstl.compiler.cost.cost_objective`,
  :class:`stepstl.control.cost.CostProblem`) with the cross-entropy method
  (:class:`~stepstl.control.SamplingOptimizer`, the usual solver of a cost MPC; the sequential
  LP of the STL path is built on the formula's min/max structure). Projected Adam is the
  alternative (``optimizer="gradient"``): on a sum of hinges it stalls where the goal's pull
  and a keep-out's push balance along the boundary (the reach-avoid test's detour).
- :class:`CostSupervisor` -- the only thing that recalls: the failure cost of the current
  sample (safety terms, deadline overruns, and the whole-task invariants -- finished goals
  kept, objects not disturbed -- priced by their negative margins) against the threshold. Run
  the loop with ``RunConfig(clause_recall=False, completion="reached")``: the clause monitors
  still record, a subtask completes once its goal's body holds at the current sample.
- :class:`CostReplanner` -- a :class:`~stepstl.runtime.Replanner` whose planner sees only the
  scalar cost and the scene snapshot (:class:`CostFeedback`: no clause, margin, signals or
  step), a history with the cost and the observations but no signals or robustness, and the
  cost terms of the previous plan in place of its formulas.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from stepstl.compiler import check_consistency, compile_plan
from stepstl.compiler.cost import CostObjective, CostWeights, cost_objective
from stepstl.compiler.plan import Plan, PlanSubtask
from stepstl.errors import PlannerError, RuntimeLoopError, SpecError
from stepstl.planner.base import RecallContext
from stepstl.runtime.executors import MpcExecutor, MpcExecutorConfig, tightened
from stepstl.runtime.invariants import Check, Observation, Supervisor
from stepstl.runtime.records import Feedback, Reason
from stepstl.runtime.replan import Attempt, Replanner
from stepstl.spec import format_issues
from stepstl.stl.ast import Formula

log = logging.getLogger(__name__)

#: The label of the cost check in history records (``invariants``): threshold - failure cost.
COST_LABEL = "cost"


class CostMpcExecutor(MpcExecutor):
    """MPC on the subtask's cost terms; see the module docstring.

    Args:
        config: the executor's settings (shared with the STL executor).
        dt: control period, s.
        weights: cost weights and threshold.
        max_iters: Adam iterations per solve (``optimizer="gradient"``).
        beta: sharpness of the softplus hinges, 1/m (a soft hinge pushes away from a boundary
            it has not reached, by about ``weight * log(2) / beta``: keep it sharp).
        optimizer: ``"sampling"`` (CEM, default) or ``"gradient"`` (projected Adam).
    """

    def __init__(self, config: MpcExecutorConfig | None = None, *, dt: float = 0.02,
                 weights: CostWeights | None = None, max_iters: int = 25,
                 beta: float = 2000.0, optimizer: str = "sampling") -> None:
        super().__init__(config, dt=dt)
        self.weights = CostWeights() if weights is None else weights
        self.max_iters = int(max_iters)
        self.beta = float(beta)
        if optimizer not in ("gradient", "sampling"):
            raise RuntimeLoopError(
                f"CostMpcExecutor optimizer must be 'gradient' or 'sampling', got {optimizer!r}")
        self.optimizer = optimizer
        self.objective: CostObjective | None = None

    def start(self, subtask: PlanSubtask, formula: Formula,
              past: Mapping[str, np.ndarray]) -> None:
        from stepstl.control import MPC, GradientConfig, GradientOptimizer
        from stepstl.control.cost import cost_problem

        if not np.isclose(subtask.dt, self.dt):
            raise RuntimeLoopError(
                f"the plan's dt is {subtask.dt:g} s but the MPC model runs at {self.dt:g} s; "
                "build CostMpcExecutor(dt=plan.dt)")
        formula = tightened(formula, subtask, self.config.invariant_margin)
        self.objective = cost_objective(subtask, weights=self.weights, formula=formula)
        names = sorted(formula.signals())
        seen = {n: np.asarray(past[n], float) for n in names if n in past}
        base = self._mpc_config()
        config = dataclasses.replace(base, cost=dataclasses.replace(base.cost, beta=self.beta))
        if self.optimizer == "sampling":
            from stepstl.control import SamplingConfig, SamplingOptimizer

            optimizer = SamplingOptimizer(SamplingConfig(target=-1e12))
        else:
            optimizer = GradientOptimizer(GradientConfig(
                max_iters=self.max_iters, min_iters=2, lr=0.1, starts=1, cold_starts=4,
                target=-1e12, tol=1e-4))
        self._mpc = MPC(self._model_for(subtask), formula, self._signals(subtask, None, None),
                        config, optimizer=optimizer,
                        problem=cost_problem(self.objective))
        self._mpc.reset(past=seen if len(seen) == len(names) and seen else None)
        # the same executor phases as the STL arm (set-down, departure, jaw axis, detour);
        # the release is not gated by a not_before hold, which the cost target drops
        self._begin(0)


class CostSupervisor:
    """The baseline's recall: the current sample's failure cost against ``weights.threshold``.

    Args:
        inner: whole-task monitors whose margins are priced into the cost (the loop's
            defaults: :func:`stepstl.runtime.default_supervisors`); they do not recall alone.
        weights: the cost weights; ``safety`` prices an inner check's negative margin.

    Attributes:
        cost: the failure cost of the latest sample.
        costs: its parts by term label (``"<clause>.<kind>"``, ``"<label>.late"``, and the inner
            checks' labels).
    """

    def __init__(self, inner: Sequence[Supervisor] = (), weights: CostWeights | None = None
                 ) -> None:
        self.inner = list(inner)
        self.weights = CostWeights() if weights is None else weights
        self.objective: CostObjective | None = None
        self.cost = 0.0
        self.costs: dict[str, float] = {}

    def start(self, plan: Plan, subtask: PlanSubtask, obs: Observation, *,
              replanned: bool = False) -> None:
        self.objective = cost_objective(subtask, obs.step - obs.local_step, self.weights)
        for sup in self.inner:
            sup.start(plan, subtask, obs, replanned=replanned)

    def complete(self, subtask: PlanSubtask, obs: Observation) -> None:
        for sup in self.inner:
            sup.complete(subtask, obs)

    def check(self, obs: Observation) -> Sequence[Check]:
        parts: dict[str, float] = {}
        if self.objective is not None and not obs.settling:
            z = {k: float(v) for k, v in obs.subtask.signals(obs.state, obs.scene).items()}
            kinds = {t.label: t.kind for t in self.objective.terms}
            parts = {k: v for k, v in self.objective.sample_costs(z, obs.local_step).items()
                     if k.endswith(".late") or kinds.get(k) == "safety"}
        for sup in self.inner:
            for c in sup.check(obs):
                parts[c.label] = self.weights.safety * max(-float(c.margin), 0.0)
        self.costs = parts
        self.cost = float(sum(parts.values()))
        return [Check(COST_LABEL, self.weights.threshold - self.cost, None)]


@dataclass(frozen=True)
class CostFeedback(Feedback):
    """What the baseline's planner gets on a recall: the scalar cost and the scene snapshot.

    The inherited clause fields are blanked (``constraint`` None, ``label`` ``"cost"``,
    ``signals`` empty, ``step``/``local_step`` -1); ``margin`` = ``rho_lo`` = ``rho_hi`` =
    threshold - cost. ``robot`` is kept (what is in the gripper, where the gripper is: part of
    the scene a camera sees).
    """

    cost: float = 0.0

    def text(self) -> str:
        what = {Reason.VIOLATION: "the MPC cost crossed its failure threshold",
                Reason.TIMEOUT: "the subtask ran out of time"}.get(self.reason, self.reason.value)
        return (f"subtask {self.subtask} ({self.description}): {what}; cost {self.cost:.4g}, "
                f"failure threshold {self.threshold:g}")

    def to_dict(self) -> dict[str, Any]:
        return {"reason": self.reason.value, "subtask": self.subtask,
                "description": self.description, "cost": self.cost,
                "threshold": self.threshold, "robot": dict(self.robot),
                "scene": self.scene.to_dict()}


def cost_feedback(fb: Feedback, cost: float, threshold: float) -> CostFeedback:
    """``fb`` reduced to the scalar cost and the snapshot."""
    return CostFeedback(reason=fb.reason, subtask=fb.subtask, description=fb.description,
                        constraint=None, label=COST_LABEL, rho_lo=threshold - cost,
                        rho_hi=threshold - cost, margin=threshold - cost, threshold=threshold,
                        step=-1, local_step=-1, signals={}, robot=fb.robot, scene=fb.scene,
                        cost=float(cost))


def cost_history(records: Sequence[Any]) -> tuple[dict[str, Any], ...]:
    """History records for the baseline's planner: time, subtask, observation, robot and the
    cost check; no signals, robustness, events or other invariants."""
    out = []
    for r in records:
        d = r.to_dict() if hasattr(r, "to_dict") else dict(r)
        d["signals"], d["robustness"], d["events"] = {}, {}, []
        d["invariants"] = {k: v for k, v in (d.get("invariants") or {}).items()
                           if k == COST_LABEL}
        out.append(d)
    return tuple(out)


def describe(objective: CostObjective) -> str:
    """The cost terms in one line (what the baseline's planner is told it planned)."""
    terms = [f"{t.weight:g}*hinge(-({t.body}))" + ("" if t.deadline is None else
             f" [late after step {t.deadline}: +{objective.weights.deadline:g}/s]")
             for t in objective.terms]
    return " + ".join(terms) or "0"


class CostReplanner(Replanner):
    """A :class:`~stepstl.runtime.Replanner` for the baseline; see the module docstring.

    Args: as :class:`Replanner`, plus ``supervisor`` (whose latest cost the feedback carries).
    """

    def __init__(self, planner: Any, request: Any, spec: Any, *, supervisor: CostSupervisor,
                 image: Any = None) -> None:
        super().__init__(planner, request, spec, image=image)
        self.supervisor = supervisor

    def __call__(self, recall: Any) -> Plan | None:
        sup = self.supervisor
        fb = cost_feedback(recall.feedback, sup.cost, sup.weights.threshold)
        completed = fb.subtask + (1 if fb.reason is Reason.COMPLETED else 0)
        if completed >= len(self.spec.subtasks):
            return None
        context = RecallContext(
            previous=self.spec, completed=completed, feedback=fb,
            formulas=tuple(describe(cost_objective(s, 0, sup.weights))
                           for s in recall.plan.subtasks),
            history=cost_history(recall.history), attempt=recall.attempt)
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
        issues = [i for i in check_consistency(plan, fb.scene)
                  if not (i.code == "not_held" and held is not None and held in i.received)]
        if issues:
            log.warning("replanned spec has consistency issues:\n%s", format_issues(issues))
        self.attempts.append(Attempt(recall.attempt, fb, spec,
                                     consistency=tuple(str(i) for i in issues)))
        self.spec = spec
        return plan


__all__ = ["COST_LABEL", "CostFeedback", "CostMpcExecutor", "CostReplanner", "CostSupervisor",
           "cost_feedback", "cost_history", "describe"]
