r"""STL-guided model-predictive control (the seed's System 1 executor).

At each control step t the controller solves

    a*_{t:t+H-1} = argmin_a  sum_k c(s_{k|t}, a_k) - lambda rho(z_{t0:t-1} ++ z_{t:t+H|t}, phi)

subject to s_{k+1|t} = f(s_{k|t}, a_k) and z_{k|t} = psi(s_{k|t}, o_t) (see
:mod:`stepstl.control.problem` for the objective, including how the trace is completed), where
t0 is the start of the subtask and z_{t0:t-1} are the samples recorded since then. It executes
a*_t, records the sample z_t, and warm-starts the next solve from the shifted plan
(a*_{t+1:t+H-1}, 0): the appended action is "stop" (zero, clamped into the action box), the
same assumption as the held terminal sample of the prediction.

Usage::

    mpc = MPC(model, phi, signals, MPCConfig(horizon=20))
    mpc.reset()                       # at the start of the subtask
    result = mpc.step(x)              # each control step; apply result.action

``signals`` is a :data:`stepstl.control.problem.SignalFn`; it is called with predicted states
and closes over the current observation of other entities, so pass a new one to
:meth:`MPC.step` when the observation changes.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from stepstl.control.dynamics import Dynamics, GripperState
from stepstl.control.linearized import LinearizedConfig, LinearizedOptimizer
from stepstl.control.milp import MILPConfig, MILPOptimizer
from stepstl.control.optimizers import (
    GradientConfig,
    GradientOptimizer,
    Optimizer,
    SamplingConfig,
    SamplingOptimizer,
)
from stepstl.control.problem import CostConfig, Problem, SignalFn, horizon_of
from stepstl.errors import ControlError, require_package
from stepstl.stl.ast import Formula

torch = require_package("torch", extra="torch", purpose="STL-guided MPC")

log = logging.getLogger(__name__)

#: Optimizer names accepted by :class:`MPCConfig`.
OPTIMIZERS = ("gradient", "milp", "sampling", "slp")


class Status(str, Enum):
    """Outcome of one solve, judged on the returned plan by exact robustness."""

    #: exact robustness of past + plan > 0 and every state bound holds along the plan
    SATISFIED = "satisfied"
    #: the plan keeps the bounds but its exact robustness is <= 0
    VIOLATES_SPEC = "violates_spec"
    #: the plan leaves the state box somewhere (robustness may be positive)
    VIOLATES_BOUNDS = "violates_bounds"


@dataclass(frozen=True)
class SolveResult:
    """One MPC solve.

    Args:
        status: see :class:`Status`.
        action: the action to execute now, ``(m,)``.
        actions: the whole plan ``(H, m)``.
        states: predicted states ``(H + 1, n)``, first the current state.
        cost: exact objective J of the plan (running cost + bound penalty - lambda rho).
        robustness: exact robustness of (past samples ++ predicted trace) at the subtask start.
        bound_violation: largest distance of a predicted state outside its box (0 if none).
        iterations: optimizer iterations.
        solve_time_s: wall time of the solve, seconds.
        warm_started: whether the solve started from the shifted previous plan.
        step: control steps since the subtask started (the number of past samples).
        sample: the signal sample ``{name: value}`` at the current state, which
            :meth:`MPC.commit` records.
    """

    status: Status
    action: np.ndarray
    actions: np.ndarray
    states: np.ndarray
    cost: float
    robustness: float
    bound_violation: float
    iterations: int
    solve_time_s: float
    warm_started: bool
    step: int
    sample: Mapping[str, float]

    @property
    def satisfied(self) -> bool:
        return self.status is Status.SATISFIED


@dataclass(frozen=True)
class MPCConfig:
    """Settings of :class:`MPC`.

    Args:
        horizon: number of planned actions H (>= 1).
        shrinking: plan only up to the formula's horizon (H shrinks as the subtask advances, as
            in a fixed-length trajectory problem); needs a bounded formula.
        optimizer: ``"slp"`` (default: sequential LP on mode-fixed exact robustness, the best
            in ``bench/mpc_speed.py`` on success and latency), ``"sampling"`` (CEM / MPPI) or
            ``"gradient"`` (Adam on smooth robustness), or ``"milp"`` (the global optimum by
            mixed-integer programming, for linear models and signals only, seconds per solve:
            see :mod:`stepstl.control.milp`); ignored when an optimizer is passed to
            :class:`MPC`.
        cost: objective weights.
        gradient: settings of the gradient optimizer.
        sampling: settings of the sampling optimizer.
        linearized: settings of the sequential-LP optimizer (``"slp"``).
        milp: settings of the mixed-integer optimizer (``"milp"``).
        seed: seed of the default random generator.
    """

    horizon: int = 20
    shrinking: bool = False
    optimizer: str = "slp"
    cost: CostConfig = field(default_factory=CostConfig)
    gradient: GradientConfig = field(default_factory=GradientConfig)
    sampling: SamplingConfig = field(default_factory=SamplingConfig)
    linearized: LinearizedConfig = field(default_factory=LinearizedConfig)
    milp: MILPConfig = field(default_factory=MILPConfig)
    seed: int = 0

    def __post_init__(self) -> None:
        if isinstance(self.horizon, bool) or not isinstance(self.horizon, int) or self.horizon < 1:
            raise ControlError(
                f"MPCConfig.horizon must be an integer number of steps >= 1, got {self.horizon!r}"
            )
        if not isinstance(self.shrinking, bool):
            raise ControlError(f"MPCConfig.shrinking must be True or False, got {self.shrinking!r}")
        if self.optimizer not in OPTIMIZERS:
            raise ControlError(
                f"MPCConfig.optimizer must be one of {', '.join(map(repr, OPTIMIZERS))}, got "
                f"{self.optimizer!r}"
            )
        for name, kind in (("cost", CostConfig), ("gradient", GradientConfig),
                           ("sampling", SamplingConfig), ("linearized", LinearizedConfig),
                           ("milp", MILPConfig)):
            if not isinstance(getattr(self, name), kind):
                raise ControlError(
                    f"MPCConfig.{name} must be a {kind.__name__}, got "
                    f"{type(getattr(self, name)).__name__}"
                )
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            raise ControlError(f"MPCConfig.seed must be an integer, got {self.seed!r}")


def make_optimizer(config: MPCConfig) -> Optimizer:
    """The optimizer named by ``config.optimizer``, with its settings."""
    if config.optimizer == "gradient":
        return GradientOptimizer(config.gradient)
    if config.optimizer == "sampling":
        return SamplingOptimizer(config.sampling)
    if config.optimizer == "milp":
        return MILPOptimizer(config.milp)
    return LinearizedOptimizer(config.linearized)


class MPC:
    """Receding-horizon controller for one subtask formula; see the module docstring.

    Args:
        dynamics: the model (:mod:`stepstl.control.dynamics`).
        formula: the active subtask's formula, intervals in control steps.
        signals: the signal map over predicted states.
        config: settings.
        optimizer: overrides ``config.optimizer``.
        generator: random source for the optimizers; default ``torch.Generator`` seeded with
            ``config.seed`` at every :meth:`reset`.
        problem: builds each solve's objective, called as
            ``problem(dynamics, formula, signals, x0, past, H, cost)``; default
            :class:`~stepstl.control.problem.Problem` (STL robustness). The cost baseline
            passes :func:`stepstl.control.cost.cost_problem` (weighted terms, the formula only
            names the recorded channels).
    """

    def __init__(self, dynamics: Dynamics, formula: Formula, signals: SignalFn,
                 config: MPCConfig = MPCConfig(), *, optimizer: Optimizer | None = None,
                 generator: torch.Generator | None = None,
                 problem: Callable[..., Problem] | None = None) -> None:
        if not isinstance(config, MPCConfig):
            raise ControlError(f"expected an MPCConfig, got {type(config).__name__}")
        if not isinstance(formula, Formula):
            raise ControlError(
                f"expected an STL formula (stepstl.stl.Formula), got {type(formula).__name__}"
            )
        if not callable(signals):
            raise ControlError(
                "signals must be a callable (states (B, T, n), actions (B, T - 1, m)) -> "
                f"{{name: (B, T)}}, got {type(signals).__name__}"
            )
        if not isinstance(dynamics, Dynamics):
            raise ControlError(
                f"dynamics must implement stepstl.control.dynamics.Dynamics, got "
                f"{type(dynamics).__name__}"
            )
        if config.shrinking and math.isinf(horizon_of(formula)):
            raise ControlError(
                "MPCConfig.shrinking needs a bounded formula, but this one has an unbounded "
                "window; bound its windows or use a fixed horizon (shrinking=False)"
            )
        self.dynamics = dynamics
        self.formula = formula
        self.signals = signals
        self.config = config
        self.optimizer = optimizer if optimizer is not None else make_optimizer(config)
        self._problem = Problem if problem is None else problem
        self._user_generator = generator
        self.reset()

    # -- state -------------------------------------------------------------------------------
    def reset(self, past: Mapping[str, np.ndarray] | None = None) -> None:
        """Start the subtask: forget the plan and the recorded samples.

        Args:
            past: samples ``{name: (P,)}`` already recorded for this subtask, if any.
        """
        names = sorted(self.formula.signals())
        self._past: dict[str, list[float]] = {n: [] for n in names}
        if past:
            lengths = set()
            for n in names:
                if n not in past:
                    raise ControlError(
                        f"past samples lack signal {n!r}, which the formula reads; give "
                        f"{names}"
                    )
                arr = np.asarray(past[n], dtype=np.float64).reshape(-1)
                lengths.add(arr.shape[0])
                self._past[n] = arr.tolist()
            if len(lengths) > 1:
                raise ControlError(f"past samples have different lengths {sorted(lengths)}")
        self._plan: np.ndarray | None = None
        self.generator = (self._user_generator if self._user_generator is not None
                          else torch.Generator().manual_seed(self.config.seed))

    @property
    def past(self) -> dict[str, np.ndarray]:
        """Samples recorded since the subtask started, ``{name: (P,)}``."""
        return {n: np.asarray(v, dtype=np.float64) for n, v in self._past.items()}

    @property
    def steps(self) -> int:
        """Control steps taken since the subtask started."""
        return len(next(iter(self._past.values()))) if self._past else 0

    @property
    def warm_start(self) -> np.ndarray | None:
        """The plan the next solve starts from ``(H', m)`` (None before the first step)."""
        return None if self._plan is None else self._plan.copy()

    def _horizon(self) -> int:
        H = self.config.horizon
        if self.config.shrinking:
            remaining = int(horizon_of(self.formula)) - self.steps
            H = min(H, max(remaining, 1))
        return H

    def _fit(self, plan: np.ndarray | None, H: int) -> np.ndarray | None:
        if plan is None:
            return None
        if plan.shape[0] >= H:
            return plan[:H]
        pad = np.clip(np.zeros((H - plan.shape[0], plan.shape[1])), self.dynamics.action_low,
                      self.dynamics.action_high)
        return np.concatenate([plan, pad], axis=0)

    # -- solving -----------------------------------------------------------------------------
    def solve(self, x: np.ndarray, *, signals: SignalFn | None = None,
              init: np.ndarray | None = None) -> SolveResult:
        """Plan from state ``x`` without committing anything.

        Args:
            x: current state ``(n,)``.
            signals: signal map for this step (default: the one given at construction).
            init: initial plan ``(H, m)``; default the shifted previous plan (cold if none).
        """
        arr = np.asarray(x, dtype=np.float64)
        n = self.dynamics.state_dim
        if arr.shape != (n,) or not np.isfinite(arr).all():
            raise ControlError(
                f"state must be {n} finite numbers (shape ({n},)), got shape {arr.shape}"
                + ("" if arr.shape != (n,) else " with NaN or inf")
            )
        H = self._horizon()
        problem = self._problem(self.dynamics, self.formula, signals or self.signals, arr,
                                self.past, H, self.config.cost)
        if init is not None:
            start = np.asarray(init, dtype=np.float64)
            if start.shape != (H, self.dynamics.action_dim) or not np.isfinite(start).all():
                raise ControlError(
                    f"initial plan must have shape (H, m) = ({H}, {self.dynamics.action_dim}) "
                    f"with finite entries, got shape {start.shape}"
                )
        else:
            start = self._fit(self._plan, H)
        t0 = time.perf_counter()
        out = self.optimizer.optimize(problem, start, self.generator)
        elapsed = time.perf_counter() - t0
        with torch.no_grad():
            plan = torch.as_tensor(out.actions, dtype=problem.dtype)[None]
            states = problem.rollout(plan)
            now = problem.signals(states, plan)
            sample = {n: float(now[n][0, 0]) for n in problem.names}
            states = states[0]
        if out.violation > 0:
            status = Status.VIOLATES_BOUNDS
        elif out.robustness > 0:
            status = Status.SATISFIED
        else:
            status = Status.VIOLATES_SPEC
        log.debug("MPC step %d: %s rho=%.4g J=%.4g iters=%d %.1f ms", self.steps, status.value,
                  out.robustness, out.objective, out.iterations, 1e3 * elapsed)
        return SolveResult(
            status=status, action=out.actions[0].copy(), actions=out.actions,
            states=states.numpy(), cost=out.objective, robustness=out.robustness,
            bound_violation=out.violation, iterations=out.iterations, solve_time_s=elapsed,
            warm_started=start is not None, step=self.steps, sample=sample,
        )

    def step(self, x: np.ndarray, *, signals: SignalFn | None = None) -> SolveResult:
        """Solve from ``x``, record the current sample and keep the shifted plan.

        Returns:
            the solve; execute ``result.action``.
        """
        result = self.solve(x, signals=signals)
        self.commit(result)
        return result

    def commit(self, result: SolveResult) -> None:
        """Record ``result.sample`` (the current sample) and shift its plan for warm start."""
        for n in self._past:
            self._past[n].append(float(result.sample[n]))
        plan = result.actions
        # the new last action is "stop" (zero, clamped into the box): the same assumption as the
        # held terminal sample of the prediction
        pad = np.clip(np.zeros((1, plan.shape[1])), self.dynamics.action_low, self.dynamics.action_high)
        self._plan = np.concatenate([plan[1:], pad], axis=0)


def gripper_command(current: GripperState, target: GripperState,
                    precondition_margin: float) -> GripperState:
    """The discrete gripper action of a skill: switch to ``target`` once its precondition holds.

    Args:
        current: the gripper's state now.
        target: the state the skill wants (CLOSED to grasp, OPEN to release).
        precondition_margin: robustness of the skill's precondition at this sample (e.g. of
            "at the pre-grasp pose"); >= 0 means it holds.

    Returns:
        ``target`` when the precondition holds, else ``current``.
    """
    if not isinstance(current, GripperState) or not isinstance(target, GripperState):
        raise ControlError(
            f"gripper states must be GripperState values, got {current!r} and {target!r}"
        )
    margin = float(precondition_margin)
    if math.isnan(margin):
        raise ControlError("precondition_margin is NaN; pass the precondition's robustness")
    return target if margin >= 0.0 else current


__all__ = [
    "MPC",
    "OPTIMIZERS",
    "MPCConfig",
    "SolveResult",
    "Status",
    "gripper_command",
    "make_optimizer",
]
