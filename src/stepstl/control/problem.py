r"""One MPC solve as a batched objective: the seed's problem at a single control step.

For actions a_{0:H-1} from the current state x_0, with predicted states x_{0:H} = rollout(x_0, a),

    J(a) = sum_k a_k^T R a_k + sum_k x_k^T Q x_k + w_b sum_k |viol(x_k)|^2
           - lambda * rho + mu sum_i max(m - rho_i, 0)

with rho = rho_beta(z_past ++ z_{0:H} ++ hold, phi, 0) and rho_i the same for each conjunct of
phi (the operands of a top-level ``and``; rho is their minimum); mu = 0 by default.

where ``z_past`` are the signal samples recorded since the subtask started (fixed, no
gradient), z_k = signals(x_k, a_k) are the predicted samples (future signals read the current
observation, which the ``signals`` callable closes over), ``viol`` is the distance of a state
outside its box, and ``hold`` repeats the last predicted sample until the trace covers the
formula's horizon (the finite-trace convention would otherwise give -inf to an ``F`` window that
opens after the prediction ends, which has no gradient; holding the terminal sample is the
prediction "the robot stops there").

:meth:`Problem.smooth` gives J with smooth robustness (torch, differentiable);
:meth:`Problem.exact` gives the exact robustness and bound violation (numpy) that decide
success and that the sampling optimizer scores with.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from stepstl.control.dynamics import Dynamics
from stepstl.errors import ControlError, require_package
from stepstl.stl.ast import And, Always, Eventually, Formula, Implies, Not, Or, Until, horizon
from stepstl.stl.robustness import robustness
from stepstl.stl.smooth import METHODS, smooth_robustness

torch = require_package("torch", extra="torch", purpose="STL-guided MPC")
Tensor = torch.Tensor

#: ``signals(states (B, T, n), actions (B, T - 1, m)) -> {name: (B, T)}``: the signal map of the
#: active subtask over predicted states. Wrap a compiled plan's map, e.g.
#: ``lambda x, a: subtask.signals(model.robot_state(x, a, held=...), scene)``.
SignalFn = Callable[[Tensor, Tensor], Mapping[str, Tensor]]


def _positive(value: object, what: str, *, zero_ok: bool = False) -> float:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or (value < 0 if zero_ok else value <= 0):
        bound = ">= 0" if zero_ok else "> 0"
        raise ControlError(f"{what} must be a finite number {bound}, got {value!r}")
    return float(value)


def _weights(value: object, size: int, what: str) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64).reshape(-1)
    if arr.size == 1:
        arr = np.full(size, float(arr[0]))
    if arr.shape != (size,) or not np.isfinite(arr).all() or (arr < 0).any():
        raise ControlError(
            f"{what} must be a number or {size} numbers, all finite and >= 0; got {value!r}"
        )
    return arr


@dataclass(frozen=True)
class CostConfig:
    """Weights of the MPC objective (see the module docstring).

    Args:
        robustness_weight: lambda > 0, the weight of the smooth robustness.
        action_weight: diagonal of R, a number or one per action coordinate (>= 0).
        state_weight: diagonal of Q, a number or one per state coordinate (>= 0).
        bound_weight: w_b >= 0, penalty on the squared distance outside the state box.
        beta: sharpness of the smooth robustness, in 1 / (signal unit); pick it so that
            beta * (typical margin) is about 5 to 50 (metres: 100 to 500).
        method: ``"logsumexp"`` or ``"softmax"`` (see :mod:`stepstl.stl.smooth`).
        hold_terminal: extend the predicted trace by its last sample to cover the horizon.
        margin: m >= 0, the robustness every conjunct of the formula should keep (signal
            units); see ``margin_weight``.
        margin_weight: mu >= 0 (0: off, the default). Each conjunct phi_i of the formula (the
            operands of a top-level ``and``; the formula itself otherwise) pays
            ``mu * max(m - rho(phi_i), 0)``. The robustness is the bottleneck conjunct alone, so
            the objective is indifferent to how close the others come, and an optimum leaves
            them grazing (an LP vertex puts them at the bottleneck's value). Under disturbances
            those near misses are what breaks: set m to a few times what one step of
            disturbance moves a signal and mu to a few tenths of lambda (the benchmark's noisy
            loops: m = 4 sigma, mu = 0.3 lambda). A mu much larger than lambda
            makes small state-bound violations (priced by ``bound_weight``) worth a little
            robustness.
    """

    robustness_weight: float = 1.0
    action_weight: float | tuple[float, ...] = 0.0
    state_weight: float | tuple[float, ...] = 0.0
    bound_weight: float = 100.0
    beta: float = 10.0
    method: str = "logsumexp"
    hold_terminal: bool = True
    margin: float = 0.0
    margin_weight: float = 0.0

    def __post_init__(self) -> None:
        _positive(self.robustness_weight, "CostConfig.robustness_weight")
        _positive(self.margin, "CostConfig.margin", zero_ok=True)
        _positive(self.margin_weight, "CostConfig.margin_weight", zero_ok=True)
        _positive(self.bound_weight, "CostConfig.bound_weight", zero_ok=True)
        _positive(self.beta, "CostConfig.beta")
        for name in ("action_weight", "state_weight"):
            value = getattr(self, name)
            arr = np.asarray(value, dtype=np.float64) if not isinstance(value, str) else None
            if arr is None or not np.isfinite(arr).all() or (arr < 0).any():
                raise ControlError(
                    f"CostConfig.{name} must be a number or a tuple of numbers >= 0, got {value!r}"
                )
        if self.method not in METHODS:
            raise ControlError(
                f"CostConfig.method must be one of {', '.join(map(repr, METHODS))}, got "
                f"{self.method!r}"
            )
        if not isinstance(self.hold_terminal, bool):
            raise ControlError(
                f"CostConfig.hold_terminal must be True or False, got {self.hold_terminal!r}"
            )


@dataclass(frozen=True)
class Evaluation:
    """Exact scores of a batch of plans (numpy, shape ``(B,)`` each).

    ``objective`` is J with exact robustness; ``violation`` is the largest distance of any
    predicted state after the current one outside its box (0 when every bound holds).
    """

    objective: np.ndarray
    robustness: np.ndarray
    violation: np.ndarray
    cost: np.ndarray


class Problem:
    """The objective of one solve; built by :class:`stepstl.control.mpc.MPC`.

    Args:
        dynamics: the model.
        formula: the active subtask formula (steps of the control period).
        signals: the signal map, see :data:`SignalFn`.
        x0: current state ``(n,)``.
        past: recorded samples ``{name: (P,)}`` since the subtask started (P may be 0).
        horizon: number of actions H >= 1.
        cost: weights.
        dtype: torch dtype of the rollouts.
    """

    def __init__(self, dynamics: Dynamics, formula: Formula, signals: SignalFn, x0: np.ndarray,
                 past: Mapping[str, np.ndarray], horizon: int, cost: CostConfig,
                 dtype=torch.float64) -> None:
        self.dynamics = dynamics
        self.formula = formula
        self.signals = signals
        self.cost = cost
        self.H = int(horizon)
        self.dtype = dtype
        n, m = dynamics.state_dim, dynamics.action_dim
        self.x0 = torch.as_tensor(np.asarray(x0, dtype=np.float64), dtype=dtype)
        self.low = torch.as_tensor(dynamics.action_low, dtype=dtype)
        self.high = torch.as_tensor(dynamics.action_high, dtype=dtype)
        slow, shigh = dynamics.state_low, dynamics.state_high
        self._bounded = bool(np.isfinite(slow).any() or np.isfinite(shigh).any())
        self.slow = torch.as_tensor(np.nan_to_num(slow, neginf=-1e300), dtype=dtype)
        self.shigh = torch.as_tensor(np.nan_to_num(shigh, posinf=1e300), dtype=dtype)
        self.R = torch.as_tensor(_weights(cost.action_weight, m, "CostConfig.action_weight"), dtype=dtype)
        self.Q = torch.as_tensor(_weights(cost.state_weight, n, "CostConfig.state_weight"), dtype=dtype)
        self._quad_state = bool((self.Q > 0).any())
        self._quad_action = bool((self.R > 0).any())
        self.names = sorted(formula.signals())
        #: the operands of a top-level ``and`` (the formula alone otherwise): what the margin
        #: hinge of :class:`CostConfig` prices one by one
        self.conjuncts: tuple[Formula, ...] = formula.args if isinstance(formula, And) else (formula,)
        self.past_np = {k: np.asarray(past[k], dtype=np.float64) for k in self.names} if past else {}
        self.P = next(iter(self.past_np.values())).shape[-1] if self.past_np else 0
        self.past_t = {k: torch.as_tensor(v, dtype=dtype) for k, v in self.past_np.items()}
        if cost.hold_terminal:
            # Memory and time follow the scored trace's length: bound it by the past plus the
            # MPC horizon, not by the task's windows (a 200 s window is 10 000 steps at dt 0.02,
            # and the batched exact scoring of a few hundred plans over it took gigabytes).
            # The trace is constant from sample P + H on, so the robustness is unchanged.
            formula = clip_windows(formula, self.P + self.H)
            self.formula = formula
            self.conjuncts = formula.args if isinstance(formula, And) else (formula,)
        hrz = horizon_of(formula)
        length = self.P + self.H + 1
        self.length = max(length, hrz + 1) if cost.hold_terminal and math.isfinite(hrz) else length

    # -- rollouts --------------------------------------------------------------------------
    def rollout(self, actions: Tensor) -> Tensor:
        """States ``(B, H + 1, n)`` of actions ``(B, H, m)``."""
        return self.dynamics.rollout(self.x0, actions)

    def trace(self, states: Tensor, actions: Tensor) -> dict[str, Tensor]:
        """The scored trace ``{name: (B, length)}``: past ++ signals(states, actions) ++ hold."""
        sig = self.signals(states, actions)
        out: dict[str, Tensor] = {}
        B = states.shape[0]
        for name in self.names:
            if name not in sig:
                raise ControlError(
                    f"the signal map gave no channel {name!r}, which the formula reads; it gave "
                    f"{sorted(sig)}; make signals() return every signal of the formula"
                )
            z = sig[name]
            if tuple(z.shape) != (B, self.H + 1):
                raise ControlError(
                    f"signal {name!r} has shape {tuple(z.shape)}, expected (B, H + 1) = "
                    f"({B}, {self.H + 1}); the signal map must keep the time axis of the states"
                )
            parts = [z]
            if self.P:
                parts.insert(0, self.past_t[name].to(z.dtype).expand(B, self.P))
            pad = self.length - self.P - self.H - 1
            if pad > 0:
                parts.append(z[:, -1:].expand(B, pad))
            out[name] = torch.cat(parts, dim=1) if len(parts) > 1 else z
        return out

    def _running_cost(self, states: Tensor, actions: Tensor) -> Tensor:
        cost = torch.zeros(states.shape[0], dtype=states.dtype)
        if self._quad_action:
            cost = cost + (actions * actions * self.R).sum(dim=(1, 2))
        if self._quad_state:
            cost = cost + (states * states * self.Q).sum(dim=(1, 2))
        return cost

    def _violation(self, states: Tensor) -> Tensor:
        """Distance outside the state box per sample and coordinate, ``(B, H + 1, n)``; zero at
        sample 0, the current state, which no plan can change (a disturbance that pushed it out
        of the box would otherwise leave every plan uncertified)."""
        v = torch.relu(states - self.shigh) + torch.relu(self.slow - states)
        return torch.cat([torch.zeros_like(v[:, :1]), v[:, 1:]], dim=1)

    # -- objectives ------------------------------------------------------------------------
    def smooth(self, actions: Tensor) -> tuple[Tensor, Tensor]:
        """Differentiable objective.

        Args:
            actions: ``(B, H, m)``.

        Returns:
            ``(J (B,), smooth robustness (B,))``.
        """
        states = self.rollout(actions)
        trace = self.trace(states, actions)
        rho = smooth_robustness(self.formula, trace, beta=self.cost.beta, method=self.cost.method)
        J = self._running_cost(states, actions) - self.cost.robustness_weight * rho
        if self.cost.margin_weight > 0:
            parts = rho[None] if len(self.conjuncts) == 1 else torch.stack([
                smooth_robustness(c, trace, beta=self.cost.beta, method=self.cost.method)
                for c in self.conjuncts])
            J = J + self.cost.margin_weight * torch.relu(self.cost.margin - parts).sum(dim=0)
        if self._bounded and self.cost.bound_weight > 0:
            J = J + self.cost.bound_weight * (self._violation(states) ** 2).sum(dim=(1, 2))
        return J, rho

    @torch.no_grad()
    def exact(self, actions: Tensor) -> Evaluation:
        """Exact scores of plans ``(B, H, m)``; see :class:`Evaluation`."""
        states = self.rollout(actions)
        trace = {k: v.detach().cpu().numpy() for k, v in self.trace(states, actions).items()}
        if self.cost.margin_weight > 0:
            # the conjuncts one by one: their minimum is the robustness, at the same cost
            parts = np.stack([np.asarray(robustness(c, trace), dtype=np.float64).reshape(-1)
                              for c in self.conjuncts])
            rho = parts.min(axis=0)
        else:
            rho = np.asarray(robustness(self.formula, trace), dtype=np.float64).reshape(-1)
        cost = self._running_cost(states, actions)
        viol = self._violation(states)
        J = cost.cpu().numpy() - self.cost.robustness_weight * rho
        if self.cost.margin_weight > 0:
            J = J + self.cost.margin_weight * np.maximum(self.cost.margin - parts, 0.0).sum(axis=0)
        if self._bounded and self.cost.bound_weight > 0:
            J = J + self.cost.bound_weight * (viol ** 2).sum(dim=(1, 2)).cpu().numpy()
        return Evaluation(J, rho, viol.amax(dim=(1, 2)).cpu().numpy(), cost.cpu().numpy())

    def clamp(self, actions: Tensor) -> Tensor:
        """Project actions ``(B, H, m)`` onto the action box."""
        return torch.maximum(torch.minimum(actions, self.high), self.low)

    def sample_uniform(self, count: int, generator: torch.Generator) -> Tensor:
        """``count`` action sequences drawn uniformly from the box, ``(count, H, m)``."""
        u = torch.rand((count, self.H, self.dynamics.action_dim), generator=generator, dtype=self.dtype)
        return self.low + (self.high - self.low) * u


def clip_windows(phi: Formula, last: int) -> Formula:
    """``phi`` with every finite interval bound above ``last`` lowered to ``last``.

    On a trace that is constant from sample ``last`` on (the held terminal sample of the
    prediction), the robustness at 0 is unchanged: every node's robustness signal is constant
    from ``last`` on, so a window ``[t+a, t+b]`` with ``b > last`` sees the same values as
    ``[t+min(a, last), t+last]`` (both reach into the constant part, or both lie in it). The
    clipped formula's horizon is at most (nesting depth) x ``last``, so the trace to score is
    as long as the past plus the MPC horizon whatever the task's windows. Unbounded windows
    are left alone (their trace is cut at its end either way); returns ``phi`` itself when
    nothing changes.
    """
    if last < 0 or not math.isfinite(horizon(phi)) or horizon(phi) <= last:
        return phi

    def go(node: Formula) -> Formula:
        match node:
            case Eventually(arg, lo, hi) | Always(arg, lo, hi):
                new = go(arg)
                lo2, hi2 = min(lo, last), min(hi, last)
                if new is arg and (lo2, hi2) == (lo, hi):
                    return node
                return type(node)(new, lo2, hi2)
            case Until(left, right, lo, hi):
                a, b = go(left), go(right)
                lo2, hi2 = min(lo, last), min(hi, last)
                if a is left and b is right and (lo2, hi2) == (lo, hi):
                    return node
                return Until(a, b, lo2, hi2)
            case Not(arg):
                new = go(arg)
                return node if new is arg else Not(new)
            case And(args) | Or(args):
                new = tuple(go(x) for x in args)
                return node if all(x is y for x, y in zip(new, args)) else type(node)(new)
            case Implies(left, right):
                a, b = go(left), go(right)
                return node if a is left and b is right else Implies(a, b)
            case _:
                return node

    return go(phi)


def horizon_of(formula: Formula) -> float:
    """The formula's horizon in steps (``inf`` when unbounded)."""
    return horizon(formula)


__all__ = ["CostConfig", "Evaluation", "Problem", "SignalFn"]
