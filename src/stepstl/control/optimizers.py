r"""Optimizers for one MPC solve: projected gradient (torch autograd) and CEM / MPPI sampling.

(The third, sequential linear programming on mode-fixed robustness, is
:mod:`stepstl.control.linearized`.)

Both take a :class:`stepstl.control.problem.Problem`, an initial plan ``(H, m)`` (the shifted
previous solution, or None for a cold start) and a ``torch.Generator``, and return an
:class:`OptimizerOutput` holding the best plan found by the *exact* objective (smooth
robustness steers the search; exact robustness decides what is kept).

* :class:`GradientOptimizer` -- Adam on the action sequence, projected onto the action box after
  every step, over ``starts`` plans in parallel (the warm start plus random ones from the box):
  the batch is one tensor, so extra starts cost little more than one. Stops after
  ``max_iters`` iterations, or earlier once at least ``min_iters`` ran, the best plan is
  certified (exact robustness > ``target`` and every bound held) and the best exact objective
  improved by less than ``tol`` in the last iteration.
* :class:`SamplingOptimizer` -- CEM (default) or MPPI: Gaussian perturbations of the nominal
  plan (drawn at a few knots and interpolated, so they are smooth in time), clamped to the box,
  scored by the exact objective in one batched robustness call; CEM refits the perturbation
  mean and spread to the best ``elite_frac`` of them, MPPI averages them with weights
  exp(-(J - min J) / (temperature * spread of J)); the best plan seen is kept.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from stepstl.control.problem import Problem
from stepstl.errors import ControlError, require_package

torch = require_package("torch", extra="torch", purpose="STL-guided MPC")
Tensor = torch.Tensor


def _count(value: object, what: str, *, minimum: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ControlError(f"{what} must be an integer >= {minimum}, got {value!r}")
    return value


def _pos(value: object, what: str, *, zero_ok: bool = False) -> float:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if not ok or (value < 0 if zero_ok else value <= 0):
        raise ControlError(
            f"{what} must be a finite number {'>= 0' if zero_ok else '> 0'}, got {value!r}"
        )
    return float(value)


@dataclass(frozen=True)
class OptimizerOutput:
    """What an optimizer found.

    Args:
        actions: best plan ``(H, m)`` (inside the action box).
        objective: its exact objective J.
        robustness: its exact robustness.
        violation: its largest state-bound violation (0 when all hold).
        cost: its running cost (without the robustness term and the bound penalty).
        iterations: optimizer iterations run.
    """

    actions: np.ndarray
    objective: float
    robustness: float
    violation: float
    cost: float
    iterations: int


class Optimizer(Protocol):
    """``optimize(problem, init (H, m) | None, generator) -> OptimizerOutput``."""

    def optimize(self, problem: Problem, init: np.ndarray | None,
                 generator: torch.Generator) -> OptimizerOutput: ...


class _Best:
    """Keeps the best plan by exact objective, certified plans first."""

    def __init__(self, target: float) -> None:
        self.target = target
        self.key: tuple[bool, float] | None = None
        self.out: tuple | None = None

    def offer(self, actions: Tensor, ev) -> float:
        ok = (ev.robustness > self.target) & (ev.violation <= 0.0)
        # certified plans beat uncertified ones; then lower objective
        score = np.where(ok, ev.objective - 1e12, ev.objective)
        i = int(np.argmin(score))
        key = (bool(ok[i]), float(ev.objective[i]))
        if self.key is None or (key[0], -key[1]) > (self.key[0], -self.key[1]):
            self.key = key
            self.out = (actions[i].detach().clone(), float(ev.objective[i]),
                        float(ev.robustness[i]), float(ev.violation[i]), float(ev.cost[i]))
        return float(ev.objective[i])

    @property
    def certified(self) -> bool:
        return bool(self.key and self.key[0])

    def output(self, iterations: int) -> OptimizerOutput:
        actions, J, rho, viol, cost = self.out  # type: ignore[misc]
        return OptimizerOutput(actions.cpu().numpy(), J, rho, viol, cost, iterations)


def _initial(problem: Problem, init: np.ndarray | None, count: int,
             generator: torch.Generator) -> Tensor:
    """``count`` starting plans: ``init`` (or zeros clamped into the box) then uniform draws."""
    H, m = problem.H, problem.dynamics.action_dim
    if init is None:
        first = problem.clamp(torch.zeros((1, H, m), dtype=problem.dtype))
    else:
        arr = np.asarray(init, dtype=np.float64)
        if arr.shape != (H, m):
            raise ControlError(
                f"initial plan must have shape (H, m) = ({H}, {m}), got {arr.shape}"
            )
        first = problem.clamp(torch.as_tensor(arr, dtype=problem.dtype).unsqueeze(0))
    if count == 1:
        return first
    return torch.cat([first, problem.sample_uniform(count - 1, generator)], dim=0)


@dataclass(frozen=True)
class GradientConfig:
    """Settings of :class:`GradientOptimizer`.

    Args:
        max_iters: iteration limit (>= 1).
        min_iters: iterations always run before the early stop is considered (>= 0).
        lr: Adam step as a fraction of the action box width (> 0).
        starts: plans optimized in parallel (>= 1); the first is the initial plan.
        cold_starts: plans in parallel when there is no initial plan (>= 1).
        target: exact robustness a plan must exceed to count as certified.
        tol: early-stop tolerance on the improvement of the best exact objective (>= 0).
    """

    max_iters: int = 60
    min_iters: int = 2
    lr: float = 0.05
    starts: int = 1
    cold_starts: int = 8
    target: float = 0.0
    tol: float = 1e-4

    def __post_init__(self) -> None:
        _count(self.max_iters, "GradientConfig.max_iters")
        _count(self.min_iters, "GradientConfig.min_iters", minimum=0)
        _pos(self.lr, "GradientConfig.lr")
        _count(self.starts, "GradientConfig.starts")
        _count(self.cold_starts, "GradientConfig.cold_starts")
        if not isinstance(self.target, (int, float)) or not math.isfinite(self.target):
            raise ControlError(f"GradientConfig.target must be a finite number, got {self.target!r}")
        _pos(self.tol, "GradientConfig.tol", zero_ok=True)


class GradientOptimizer:
    """Projected Adam on smooth robustness; see the module docstring."""

    def __init__(self, config: GradientConfig = GradientConfig()) -> None:
        if not isinstance(config, GradientConfig):
            raise ControlError(f"expected a GradientConfig, got {type(config).__name__}")
        self.config = config

    def optimize(self, problem: Problem, init: np.ndarray | None,
                 generator: torch.Generator) -> OptimizerOutput:
        cfg = self.config
        count = cfg.starts if init is not None else cfg.cold_starts
        plans = _initial(problem, init, count, generator)
        width = float((problem.high - problem.low).mean())
        params = plans.clone().requires_grad_(True)
        opt = torch.optim.Adam([params], lr=cfg.lr * width, betas=(0.9, 0.99))
        best = _Best(cfg.target)
        # score the starting plans too: a warm start that is already good is kept
        best.offer(plans, problem.exact(plans))
        last = best.key[1]  # type: ignore[index]
        it = 0
        for it in range(1, cfg.max_iters + 1):
            opt.zero_grad(set_to_none=True)
            J, _ = problem.smooth(params)
            J.sum().backward()
            opt.step()
            with torch.no_grad():
                params.copy_(problem.clamp(params))
                best.offer(params, problem.exact(params))
            now = best.key[1]  # type: ignore[index]
            if it >= cfg.min_iters and best.certified and last - now <= cfg.tol * max(1.0, abs(last)):
                break
            last = now
        return best.output(it)


SAMPLING_METHODS = ("cem", "mppi")


@dataclass(frozen=True)
class SamplingConfig:
    """Settings of :class:`SamplingOptimizer`.

    Args:
        method: ``"cem"`` (cross-entropy: refit mean and spread to the elite plans) or
            ``"mppi"`` (exponentially weighted average, fixed spread).
        samples: plans drawn per iteration (>= 2).
        iters: iterations from a warm start (>= 1).
        cold_iters: iterations from a cold start (>= 1).
        noise: initial spread (standard deviation) as a fraction of the action box width,
            from a warm start (> 0).
        cold_noise: the same from a cold start (> 0).
        knots: perturbations are drawn at this many knots per action coordinate and linearly
            interpolated over the horizon (smooth perturbations, fewer dimensions to search);
            0 draws every step independently.
        elite_frac: CEM: fraction of samples refitted to (0 < f <= 0.5).
        smoothing: CEM: weight of the new fit in the mean / spread update (0 < a <= 1).
        min_noise: CEM: spread floor, as a fraction of the box width (>= 0).
        temperature: MPPI: temperature in units of the objective's spread over the samples
            (> 0).
        target: exact robustness a plan must exceed to count as certified.
        early_stop: stop once a certified plan is found and the best objective improved by less
            than ``tol`` (relative) in an iteration.
        tol: tolerance of the early stop (>= 0).
    """

    method: str = "cem"
    samples: int = 256
    iters: int = 3
    cold_iters: int = 15
    noise: float = 0.1
    cold_noise: float = 0.5
    knots: int = 6
    elite_frac: float = 0.1
    smoothing: float = 0.8
    min_noise: float = 0.02
    temperature: float = 0.1
    target: float = 0.0
    early_stop: bool = True
    tol: float = 1e-3

    def __post_init__(self) -> None:
        if self.method not in SAMPLING_METHODS:
            raise ControlError(
                f"SamplingConfig.method must be one of {', '.join(map(repr, SAMPLING_METHODS))}, "
                f"got {self.method!r}"
            )
        _count(self.samples, "SamplingConfig.samples", minimum=2)
        _count(self.iters, "SamplingConfig.iters")
        _count(self.cold_iters, "SamplingConfig.cold_iters")
        _pos(self.noise, "SamplingConfig.noise")
        _pos(self.cold_noise, "SamplingConfig.cold_noise")
        _count(self.knots, "SamplingConfig.knots", minimum=0)
        if self.knots == 1:
            raise ControlError("SamplingConfig.knots must be 0 (no interpolation) or >= 2, got 1")
        ef = self.elite_frac
        if isinstance(ef, bool) or not isinstance(ef, (int, float)) or not 0 < ef <= 0.5:
            raise ControlError(f"SamplingConfig.elite_frac must be in (0, 0.5], got {ef!r}")
        a = self.smoothing
        if isinstance(a, bool) or not isinstance(a, (int, float)) or not 0 < a <= 1:
            raise ControlError(f"SamplingConfig.smoothing must be in (0, 1], got {a!r}")
        _pos(self.min_noise, "SamplingConfig.min_noise", zero_ok=True)
        _pos(self.temperature, "SamplingConfig.temperature")
        if not isinstance(self.target, (int, float)) or not math.isfinite(self.target):
            raise ControlError(f"SamplingConfig.target must be a finite number, got {self.target!r}")
        if not isinstance(self.early_stop, bool):
            raise ControlError(f"SamplingConfig.early_stop must be True or False, got {self.early_stop!r}")
        _pos(self.tol, "SamplingConfig.tol", zero_ok=True)


def _interpolation(H: int, knots: int, dtype) -> Tensor | None:
    """``(H, K)`` matrix mapping K knot values to H steps by linear interpolation."""
    if knots == 0 or knots >= H:
        return None
    pos = np.linspace(0.0, knots - 1.0, H)
    lo = np.clip(np.floor(pos).astype(int), 0, knots - 2)
    frac = pos - lo
    W = np.zeros((H, knots))
    W[np.arange(H), lo] = 1.0 - frac
    W[np.arange(H), lo + 1] = frac
    return torch.as_tensor(W, dtype=dtype)


class SamplingOptimizer:
    """CEM / MPPI over batched exact robustness; see the module docstring.

    The search runs in a perturbation space: plan = clamp(nominal + W e), where e are knot
    values ``(K, m)`` (or per-step values) and W interpolates them over the horizon. Each
    iteration draws ``samples`` perturbations from N(mu, diag(sigma^2)); sample 0 is the mean
    itself, so the returned plan is never worse than the initial one.
    """

    def __init__(self, config: SamplingConfig = SamplingConfig()) -> None:
        if not isinstance(config, SamplingConfig):
            raise ControlError(f"expected a SamplingConfig, got {type(config).__name__}")
        self.config = config

    @torch.no_grad()
    def optimize(self, problem: Problem, init: np.ndarray | None,
                 generator: torch.Generator) -> OptimizerOutput:
        cfg = self.config
        cold = init is None
        iters = cfg.cold_iters if cold else cfg.iters
        nominal = _initial(problem, init, 1, generator)[0]  # (H, m)
        H, m = nominal.shape
        W = _interpolation(H, cfg.knots, problem.dtype)
        K = H if W is None else W.shape[1]
        width = problem.high - problem.low  # (m,)
        mu = torch.zeros((K, m), dtype=problem.dtype)
        sigma = (cfg.cold_noise if cold else cfg.noise) * width.expand(K, m).clone()
        floor = cfg.min_noise * width
        n_elite = max(2, round(cfg.elite_frac * cfg.samples))
        best = _Best(cfg.target)
        last = math.inf
        it = 0
        for it in range(1, iters + 1):
            e = mu + sigma * torch.randn((cfg.samples, K, m), generator=generator, dtype=problem.dtype)
            e[0] = mu
            delta = e if W is None else torch.einsum("hk,bkm->bhm", W, e)
            plans = problem.clamp(nominal + delta)
            ev = problem.exact(plans)
            best.offer(plans, ev)
            J = torch.as_tensor(ev.objective, dtype=problem.dtype)
            if cfg.method == "cem":
                idx = torch.topk(-J, n_elite).indices
                elite = e[idx]
                a = cfg.smoothing
                mu = (1 - a) * mu + a * elite.mean(dim=0)
                sigma = torch.maximum((1 - a) * sigma + a * elite.std(dim=0), floor)
            else:
                spread = torch.clamp(J.std(), min=1e-9)
                w = torch.softmax(-(J - J.min()) / (cfg.temperature * spread), dim=0)
                mu = (w[:, None, None] * e).sum(dim=0)
            now = best.key[1]  # type: ignore[index]
            if cfg.early_stop and best.certified and last - now <= cfg.tol * max(1.0, abs(last)):
                break
            last = now
        delta = mu if W is None else W @ mu
        final = problem.clamp(nominal + delta).unsqueeze(0)
        best.offer(final, problem.exact(final))
        return best.output(it)


__all__ = [
    "SAMPLING_METHODS", "GradientConfig", "GradientOptimizer", "Optimizer", "OptimizerOutput", "SamplingConfig",
    "SamplingOptimizer",
]
