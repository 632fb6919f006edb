r"""The second compile target: a compiled subtask as weighted MPC cost terms (the VLM-MPC-Cost
baseline of the seed, as an ablation of the STL representation).

The same task spec goes through the same compiler to the same predicate channels; this module
then reads each clause of a subtask with its temporal structure removed:

================  ==========================================================================
clause kind       cost term
================  ==========================================================================
``goal``,         ``goal`` term: ``w_goal * h(-rho(body, z_k))`` at every predicted sample,
``min_lift``      where ``body`` is the clause without temporal operators; a finite window
                  survives only as a deadline: from the window's end on, the term is also a
                  *failure* cost growing by ``w_deadline`` per second late
``not_before``    dropped: "not yet" has no cost without a clock the cost can read, the
                  deadline penalty is all a window keeps
any other         ``safety`` term: ``w_safety * h(-rho(body, z_k))`` at every predicted sample
(``guard``,
``avoid``, ...)
================  ==========================================================================

with ``h`` the hinge ``max(., 0)`` (``softplus`` in the differentiable objective). The failure
cost of a sample (what the recall threshold is compared with) is the sum of its safety terms
and its deadline overrun; the goal's distance is progress, not failure. ``body`` keeps the
boolean structure of the clause (``and`` -> min, ``or`` -> max of the predicate margins) but no
operator reads another sample: ``F``/``G`` are replaced by their operand and ``a U b`` by ``b``.
So an ordering inside one clause, a hold time, or an "after" survive only as what the goal's
sequence of subtasks expresses.

:func:`cost_objective` builds the terms of one activation of a subtask (task-anchored deadlines
shift by the activation's start, as :meth:`PlanSubtask.formula_at` shifts windows).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from stepstl.compiler.plan import PlanSubtask
from stepstl.errors import SpecError
from stepstl.stl.ast import (
    TRUE,
    Always,
    And,
    Eventually,
    Formula,
    Implies,
    Not,
    Or,
    Until,
)
from stepstl.stl.robustness import robustness_signal

#: Clause kinds compiled to goal terms (progress, with a deadline).
GOAL_KINDS = ("goal", "min_lift")
#: Clause kinds a cost cannot express and that are dropped.
DROPPED_KINDS = ("not_before",)


@dataclass(frozen=True)
class CostWeights:
    """Weights of the cost target and the failure threshold of its recall.

    Args:
        goal: weight of a goal term (per metre of the goal's margin, per sample).
        safety: weight of a safety term (per metre, per sample).
        deadline: failure cost per second after a goal's deadline, per metre of its margin.
        threshold: the recall fires once a sample's failure cost exceeds this value.
    """

    goal: float = 1.0
    safety: float = 50.0
    deadline: float = 5.0
    threshold: float = 0.0

    def __post_init__(self) -> None:
        for name in ("goal", "safety", "deadline", "threshold"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                    or v < 0:
                raise SpecError(
                    f"CostWeights.{name} must be a finite number >= 0, got {v!r}; e.g. "
                    f"CostWeights({name}={getattr(CostWeights, name)})")


@dataclass(frozen=True)
class CostTerm:
    """One weighted term.

    Attributes:
        label: ``"<clause index>.<kind>"``, as the clause's label in history records.
        kind: ``"goal"`` or ``"safety"``.
        body: the clause without temporal operators (reads one sample).
        weight: its weight.
        deadline: for a goal with a finite window, the step (on the activation's clock) after
            which lateness is a failure cost; None otherwise.
    """

    label: str
    kind: str
    body: Formula
    weight: float
    deadline: int | None = None


@dataclass(frozen=True)
class CostObjective:
    """The cost terms of one subtask activation, see the module docstring.

    Attributes:
        terms: the terms.
        weights: the weights they were built with (``deadline``, ``threshold``).
        dt: seconds per step.
        dropped: labels of clauses the cost cannot express.
    """

    terms: tuple[CostTerm, ...]
    weights: CostWeights
    dt: float
    dropped: tuple[str, ...] = ()

    @property
    def names(self) -> tuple[str, ...]:
        """Channels the terms read."""
        out: set[str] = set()
        for t in self.terms:
            out |= t.body.signals()
        return tuple(sorted(out))

    def margins(self, trace: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Each term's body margin at every sample (exact), ``{label: (..., T)}``."""
        shape = np.shape(next(iter(trace.values()))) if trace else (1,)
        # a body without signals is a constant: only an empty window's ``!true`` gets here
        return {t.label: robustness_signal(t.body, {n: trace[n] for n in t.body.signals()})
                if t.body.signals() else np.full(shape, -math.inf)
                for t in self.terms}

    def sample_costs(self, z: Mapping[str, float], step: int) -> dict[str, float]:
        """Weighted cost of every term at one sample taken ``step`` steps into the activation
        (goal terms: their progress cost; ``"<label>.late"``: a goal's deadline overrun)."""
        trace = {n: np.asarray([float(z[n])]) for n in self.names}
        out: dict[str, float] = {}
        for t, m in zip(self.terms, self.margins(trace).values()):
            h = max(-float(m[0]), 0.0)
            out[t.label] = t.weight * h
            if t.deadline is not None and step > t.deadline:
                out[f"{t.label}.late"] = self.weights.deadline * h * (step - t.deadline) * self.dt
        return out

    def failure_cost(self, z: Mapping[str, float], step: int) -> float:
        """The sample's failure cost: safety terms plus deadline overruns."""
        kinds = {t.label: t.kind for t in self.terms}
        return float(sum(v for k, v in self.sample_costs(z, step).items()
                         if k.endswith(".late") or kinds.get(k) == "safety"))


def atemporal(phi: Formula) -> Formula:
    """``phi`` with every temporal operator removed: ``F``/``G`` -> operand, ``a U b`` -> ``b``
    (what a single sample can say about the clause)."""
    match phi:
        case Eventually(arg, _, _) | Always(arg, _, _):
            return atemporal(arg)
        case Until(_, right, _, _):
            return atemporal(right)
        case Not(arg):
            return Not(atemporal(arg))
        case And(args):
            return And(tuple(atemporal(a) for a in args))
        case Or(args):
            return Or(tuple(atemporal(a) for a in args))
        case Implies(left, right):
            return Implies(atemporal(left), atemporal(right))
        case _:
            return phi


def _deadline(phi: Formula) -> int | None:
    """The last step of the clause's outer ``F`` window, when finite."""
    if isinstance(phi, Eventually) and math.isfinite(phi.hi):
        return int(phi.hi)
    if isinstance(phi, Until) and math.isfinite(phi.hi):
        return int(phi.hi)
    return None


def cost_objective(subtask: PlanSubtask, start_step: int = 0,
                   weights: CostWeights | None = None, *,
                   formula: Formula | None = None) -> CostObjective:
    """The cost terms of ``subtask`` activated at task step ``start_step``.

    Args:
        subtask: the compiled subtask (its clauses and channels).
        start_step: the task step it became active (task-anchored deadlines shift by it).
        weights: term weights and the failure threshold (default :class:`CostWeights`).
        formula: the activation's formula to read the clauses from, when it is not
            ``subtask.formula_at(start_step)`` (an executor's tightened copy, conjunct per
            clause).

    Raises:
        SpecError: ``formula`` does not have one conjunct per clause.
    """
    weights = CostWeights() if weights is None else weights
    phi = subtask.formula_at(start_step) if formula is None else formula
    parts = phi.args if len(subtask.clauses) > 1 and isinstance(phi, And) else (phi,)
    if len(parts) != len(subtask.clauses):
        raise SpecError(
            f"subtask {subtask.index}: the formula has {len(parts)} conjuncts for "
            f"{len(subtask.clauses)} clauses; pass subtask.formula_at(start) or a copy of it "
            "with one conjunct per clause")
    terms: list[CostTerm] = []
    dropped: list[str] = []
    for i, (clause, part) in enumerate(zip(subtask.clauses, parts)):
        label = f"{i}.{clause.kind}"
        if clause.kind in DROPPED_KINDS:
            dropped.append(label)
            continue
        body = atemporal(part)
        if body == TRUE:
            continue
        if clause.kind in GOAL_KINDS:
            terms.append(CostTerm(label, "goal", body, weights.goal, _deadline(part)))
        else:
            terms.append(CostTerm(label, "safety", body, weights.safety))
    return CostObjective(tuple(terms), weights, float(subtask.dt), tuple(dropped))


def is_predicate_only(phi: Formula) -> bool:
    """Whether ``phi`` has no temporal operator (a cost term's body)."""
    match phi:
        case Eventually() | Always() | Until():
            return False
        case Not(arg):
            return is_predicate_only(arg)
        case And(args) | Or(args):
            return all(is_predicate_only(a) for a in args)
        case Implies(left, right):
            return is_predicate_only(left) and is_predicate_only(right)
        case _:
            return True


__all__ = ["CostObjective", "CostTerm", "CostWeights", "atemporal", "cost_objective",
           "is_predicate_only"]
