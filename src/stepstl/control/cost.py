r"""MPC on a weighted cost instead of STL robustness (the VLM-MPC-Cost baseline's objective).

For actions a_{0:H-1} from the current state, with predicted samples z_{0:H},

    J(a) = sum_k a_k^T R a_k + w_b sum_k |viol(x_k)|^2
           + sum_{k=1..H} sum_terms w_i (1 + late_i(k)) h(-rho(body_i, z_k))

where the terms come from :func:`stepstl.compiler.cost.cost_objective` (no temporal operator:
each body reads one sample), ``h`` is ``softplus_beta`` in :meth:`CostProblem.smooth` and the
hinge ``max(., 0)`` in :meth:`CostProblem.exact`, and ``late_i(k)`` is the deadline penalty
(``w_deadline / w_i`` per second after a goal term's deadline, 0 before and for safety terms).
The current sample z_0 is left out: no plan changes it. Nothing of the samples recorded before
this solve enters the objective (a cost has no memory), so ``past`` only sets the step count
that the deadlines are measured on.

The "robustness" this problem reports (what :class:`stepstl.control.MPC` and its optimizers
call ``robustness``) is minus the plan's largest failure cost per sample (safety terms and
deadline overruns): >= 0 exactly when the plan keeps every safety term at zero; an optimizer
certifies a plan above its ``target``, so run it with a slightly negative target.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from stepstl.compiler.cost import CostObjective
from stepstl.control.dynamics import Dynamics
from stepstl.control.problem import CostConfig, Evaluation, Problem, SignalFn
from stepstl.errors import ControlError, require_package
from stepstl.stl.ast import Formula
from stepstl.stl.robustness import robustness_signal
from stepstl.stl.smooth import smooth_robustness_signal

torch = require_package("torch", extra="torch", purpose="cost-based MPC")
Tensor = torch.Tensor


class CostProblem(Problem):
    """The objective of one cost-MPC solve; see the module docstring.

    Args: as :class:`~stepstl.control.problem.Problem`, plus ``objective`` (the cost terms).
    The ``formula`` only names the channels recorded as the past (the STL path's bookkeeping);
    it is not scored.
    """

    def __init__(self, dynamics: Dynamics, formula: Formula, signals: SignalFn, x0: np.ndarray,
                 past: Mapping[str, np.ndarray], horizon: int, cost: CostConfig,
                 objective: CostObjective, dtype=torch.float64) -> None:
        if not isinstance(objective, CostObjective):
            raise ControlError(f"expected a CostObjective, got {type(objective).__name__}")
        super().__init__(dynamics, formula, signals, x0, past, horizon, cost, dtype)
        self.objective = objective
        steps = self.P + torch.arange(self.H + 1, dtype=dtype)
        self._late = {}  # label -> (H + 1,) seconds after the term's deadline
        for t in objective.terms:
            if t.deadline is not None:
                self._late[t.label] = torch.clamp(steps - t.deadline, min=0.0) * objective.dt

    def _terms(self, states: Tensor, actions: Tensor, smooth: bool) -> tuple[Tensor, Tensor]:
        """``(sum of weighted terms over the plan (B,), largest failure cost per sample (B,))``."""
        sig = self.signals(states, actions)
        B = states.shape[0]
        total = torch.zeros(B, dtype=states.dtype)
        failure = torch.zeros((B, self.H + 1), dtype=states.dtype)
        beta = self.cost.beta
        w_late = self.objective.weights.deadline
        for t in self.objective.terms:
            names = sorted(t.body.signals())
            missing = [n for n in names if n not in sig]
            if missing:
                raise ControlError(
                    f"the signal map gave no channel {missing[0]!r}, which cost term {t.label} "
                    f"reads; it gave {sorted(sig)}")
            trace = {n: sig[n] for n in names}
            if smooth:
                rho = smooth_robustness_signal(t.body, trace, beta=beta, method=self.cost.method)
                h = torch.nn.functional.softplus(-rho, beta=beta)
            else:
                rho = torch.as_tensor(robustness_signal(
                    t.body, {n: v.detach().cpu().numpy() for n, v in trace.items()}),
                    dtype=states.dtype)
                h = torch.relu(-rho)
            h = h[:, 1:]  # the current sample is no plan's doing
            late = self._late.get(t.label)
            scale = t.weight if late is None else t.weight + w_late * late[1:]
            total = total + (scale * h).sum(dim=1)
            if t.kind == "safety":
                failure[:, 1:] += t.weight * h
            elif late is not None:
                failure[:, 1:] += w_late * late[1:] * h
        return total, failure.amax(dim=1)

    def smooth(self, actions: Tensor) -> tuple[Tensor, Tensor]:
        """``(J (B,), -failure (B,))`` with softplus hinges (differentiable)."""
        states = self.rollout(actions)
        total, failure = self._terms(states, actions, smooth=True)
        J = self._running_cost(states, actions) + total
        if self._bounded and self.cost.bound_weight > 0:
            J = J + self.cost.bound_weight * (self._violation(states) ** 2).sum(dim=(1, 2))
        return J, -failure

    @torch.no_grad()
    def exact(self, actions: Tensor) -> Evaluation:
        """Exact scores with hinges; ``robustness`` is minus the largest failure cost."""
        states = self.rollout(actions)
        total, failure = self._terms(states, actions, smooth=False)
        cost = self._running_cost(states, actions)
        viol = self._violation(states)
        J = cost + total
        if self._bounded and self.cost.bound_weight > 0:
            J = J + self.cost.bound_weight * (viol ** 2).sum(dim=(1, 2))
        return Evaluation(J.cpu().numpy(), (-failure).cpu().numpy(),
                          viol.amax(dim=(1, 2)).cpu().numpy(), cost.cpu().numpy())


def cost_problem(objective: CostObjective):
    """A problem factory for :class:`stepstl.control.MPC` (``problem=``) that scores
    ``objective`` instead of the formula."""

    def make(dynamics, formula, signals, x0, past, horizon, cost):
        return CostProblem(dynamics, formula, signals, x0, past, horizon, cost, objective)

    return make


__all__ = ["CostProblem", "cost_problem"]
