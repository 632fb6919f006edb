r"""Dynamics models for STL-guided MPC: s_{k+1} = f(s_k, a_k), batched and differentiable.

Every model works on torch tensors with a leading batch axis and rolls out a whole action
sequence at once: ``rollout(x0 (B, n), actions (B, H, m)) -> states (B, H + 1, n)`` with
``states[:, 0] = x0``. Action bounds are boxes (``action_low``, ``action_high``, shape ``(m,)``);
optimizers keep every action inside them. State bounds are boxes too (``state_low``,
``state_high``, ``-inf``/``+inf`` where free); the controller penalizes leaving them and
certifies them exactly.

Models:

* :class:`EndEffectorKinematics` -- the manipulator's tool point under a velocity command,
  p_{k+1} = p_k + dt v_k with |v_k|_inf <= v_max; with ``accel_limit`` set the state carries
  the velocity and the action is an acceleration, p_{k+1} = p_k + dt v_k + dt^2/2 a_k,
  v_{k+1} = v_k + dt a_k. The gripper is a discrete :class:`GripperState` outside the
  continuous state: it does not change inside a horizon (the skill opens or closes it when its
  precondition holds, see :func:`stepstl.control.mpc.gripper_command`); a held object's centre
  is the end-effector point, so it moves with the end effector.
* :class:`DoubleIntegrator` -- x = [p, v] in d dimensions, p' = p + v, v' = v + u (stlpy's
  ``DoubleIntegrator(d)`` with dt = 1, used by the benchmark problems).
* :class:`Unicycle` -- x = [px, py, theta], u = [v, omega], forward Euler with step dt.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum
from typing import Protocol, runtime_checkable

import numpy as np

from stepstl.errors import ControlError, require_package

torch = require_package("torch", extra="torch", purpose="MPC dynamics")
Tensor = torch.Tensor


@runtime_checkable
class Dynamics(Protocol):
    """A batched discrete-time model. Shapes: state ``(B, n)``, action ``(B, m)``."""

    @property
    def state_dim(self) -> int: ...

    @property
    def action_dim(self) -> int: ...

    @property
    def action_low(self) -> np.ndarray: ...

    @property
    def action_high(self) -> np.ndarray: ...

    @property
    def state_low(self) -> np.ndarray: ...

    @property
    def state_high(self) -> np.ndarray: ...

    def step(self, x: Tensor, a: Tensor) -> Tensor:
        """One step: ``(B, n), (B, m) -> (B, n)``."""
        ...

    def rollout(self, x0: Tensor, actions: Tensor) -> Tensor:
        """``(B, n), (B, H, m) -> (B, H + 1, n)``, first sample ``x0``."""
        ...


def _box(values: object, size: int, what: str, fill: float) -> np.ndarray:
    if values is None:
        return np.full(size, fill)
    arr = np.asarray(values, dtype=np.float64).reshape(-1)
    if arr.size == 1:
        arr = np.full(size, float(arr[0]))
    if arr.shape != (size,) or np.isnan(arr).any():
        raise ControlError(
            f"{what} must be a number or {size} numbers without NaN; got {values!r}; "
            f"give one bound per {'action' if 'action' in what else 'state'} coordinate"
        )
    return arr


def _check_boxes(low: np.ndarray, high: np.ndarray, what: str, finite: bool) -> None:
    if finite and not (np.isfinite(low).all() and np.isfinite(high).all()):
        raise ControlError(
            f"{what} bounds must be finite, got low={low.tolist()}, high={high.tolist()}; "
            "optimizers sample and clamp inside them"
        )
    if (low > high).any():
        raise ControlError(
            f"{what} bounds are unordered: low={low.tolist()} > high={high.tolist()} somewhere; "
            "give low <= high in every coordinate"
        )


class _Base:
    """Shared rollout and bound bookkeeping; subclasses define ``step``."""

    _n: int
    _m: int
    _alow: np.ndarray
    _ahigh: np.ndarray
    _slow: np.ndarray
    _shigh: np.ndarray

    @property
    def state_dim(self) -> int:
        return self._n

    @property
    def action_dim(self) -> int:
        return self._m

    @property
    def action_low(self) -> np.ndarray:
        return self._alow.copy()

    @property
    def action_high(self) -> np.ndarray:
        return self._ahigh.copy()

    @property
    def state_low(self) -> np.ndarray:
        return self._slow.copy()

    @property
    def state_high(self) -> np.ndarray:
        return self._shigh.copy()

    def step(self, x: Tensor, a: Tensor) -> Tensor:  # pragma: no cover - overridden
        raise NotImplementedError

    def rollout(self, x0: Tensor, actions: Tensor) -> Tensor:
        """Roll out ``actions`` from ``x0``.

        Args:
            x0: initial states, shape ``(B, n)`` (or ``(n,)``, broadcast over the batch).
            actions: shape ``(B, H, m)``.

        Returns:
            states of shape ``(B, H + 1, n)``; ``states[:, 0]`` is ``x0``.
        """
        if actions.ndim != 3 or actions.shape[-1] != self._m:
            raise ControlError(
                f"actions must have shape (B, H, {self._m}), got {tuple(actions.shape)}"
            )
        x = x0.expand(actions.shape[0], self._n) if x0.ndim == 1 else x0
        out = [x]
        for k in range(actions.shape[1]):
            x = self.step(x, actions[:, k])
            out.append(x)
        return torch.stack(out, dim=1)


class LinearDynamics(_Base):
    r"""x_{k+1} = A x_k + B u_k, rolled out in closed form.

    The whole horizon is one matrix product: x_k = A^k x_0 + sum_{j<k} A^{k-1-j} B u_j, so a
    rollout costs a single batched ``einsum`` rather than H small steps.

    Args:
        A: ``(n, n)``; B: ``(n, m)``.
        action_low, action_high: finite action box, ``(m,)`` or a scalar.
        state_low, state_high: state box, ``(n,)`` or a scalar; +-inf where free.
    """

    def __init__(self, A, B, *, action_low, action_high, state_low=None, state_high=None) -> None:
        A = np.asarray(A, dtype=np.float64)
        B = np.asarray(B, dtype=np.float64)
        if A.ndim != 2 or A.shape[0] != A.shape[1] or B.ndim != 2 or B.shape[0] != A.shape[0]:
            raise ControlError(
                f"A must be (n, n) and B (n, m) with the same n; got A {A.shape}, B {B.shape}"
            )
        self._n, self._m = B.shape
        self.A, self.B = A, B
        self._alow = _box(action_low, self._m, "action_low", -math.inf)
        self._ahigh = _box(action_high, self._m, "action_high", math.inf)
        _check_boxes(self._alow, self._ahigh, "action", finite=True)
        self._slow = _box(state_low, self._n, "state_low", -math.inf)
        self._shigh = _box(state_high, self._n, "state_high", math.inf)
        _check_boxes(self._slow, self._shigh, "state", finite=False)
        self._cache: dict[tuple, tuple[Tensor, Tensor]] = {}

    def step(self, x: Tensor, a: Tensor) -> Tensor:
        A = torch.as_tensor(self.A, dtype=x.dtype)
        B = torch.as_tensor(self.B, dtype=x.dtype)
        return x @ A.T + a @ B.T

    def _maps(self, H: int, dtype) -> tuple[Tensor, Tensor]:
        key = (H, dtype)
        hit = self._cache.get(key)
        if hit is None:
            n, m = self._n, self._m
            powers = [np.eye(n)]
            for _ in range(H):
                powers.append(self.A @ powers[-1])
            free = np.stack(powers)  # (H + 1, n, n): x_k = A^k x0
            forced = np.zeros((H + 1, H, n, m))  # x_k += A^{k-1-j} B u_j
            for k in range(1, H + 1):
                for j in range(k):
                    forced[k, j] = powers[k - 1 - j] @ self.B
            hit = (torch.as_tensor(free, dtype=dtype), torch.as_tensor(forced, dtype=dtype))
            self._cache[key] = hit
        return hit

    def rollout(self, x0: Tensor, actions: Tensor) -> Tensor:
        if actions.ndim != 3 or actions.shape[-1] != self._m:
            raise ControlError(
                f"actions must have shape (B, H, {self._m}), got {tuple(actions.shape)}"
            )
        free, forced = self._maps(actions.shape[1], actions.dtype)
        x0 = x0.to(actions.dtype)
        base = torch.einsum("kij,...j->...ki", free, x0)
        if base.ndim == 2:
            base = base.unsqueeze(0)
        return base + torch.einsum("kjim,bjm->bki", forced, actions)


class DoubleIntegrator(LinearDynamics):
    """stlpy's double integrator in ``d`` dimensions, dt = 1: x = [p (d), v (d)], u (d).

    p_{k+1} = p_k + v_k, v_{k+1} = v_k + u_k.
    """

    def __init__(self, d: int = 2, *, u_max: float = 0.5, p_low=0.0, p_high=10.0, v_max: float = 1.0):
        if isinstance(d, bool) or not isinstance(d, int) or d < 1:
            raise ControlError(f"d must be a positive integer dimension, got {d!r}")
        I, Z = np.eye(d), np.zeros((d, d))
        A = np.block([[I, I], [Z, I]])
        B = np.block([[Z], [I]])
        low = np.concatenate([_box(p_low, d, "state_low", -math.inf), np.full(d, -v_max)])
        high = np.concatenate([_box(p_high, d, "state_high", math.inf), np.full(d, v_max)])
        super().__init__(A, B, action_low=-u_max, action_high=u_max, state_low=low, state_high=high)
        self.d = d


class Unicycle(_Base):
    """x = [px, py, theta], u = [v, omega]; forward Euler with step ``dt`` (stlpy's Unicycle).

    px' = px + dt v cos(theta), py' = py + dt v sin(theta), theta' = theta + dt omega.
    """

    def __init__(self, dt: float = 0.1, *, action_low=(0.0, -5.0), action_high=(10.0, 5.0),
                 state_low=(-10.0, -10.0, -2 * math.pi), state_high=(10.0, 10.0, 2 * math.pi)):
        if not (isinstance(dt, (int, float)) and dt > 0 and math.isfinite(dt)):
            raise ControlError(f"dt must be a positive number of seconds, got {dt!r}")
        self.dt = float(dt)
        self._n, self._m = 3, 2
        self._alow = _box(action_low, 2, "action_low", -math.inf)
        self._ahigh = _box(action_high, 2, "action_high", math.inf)
        _check_boxes(self._alow, self._ahigh, "action", finite=True)
        self._slow = _box(state_low, 3, "state_low", -math.inf)
        self._shigh = _box(state_high, 3, "state_high", math.inf)
        _check_boxes(self._slow, self._shigh, "state", finite=False)

    def step(self, x: Tensor, a: Tensor) -> Tensor:
        th = x[:, 2]
        v = a[:, 0]
        return torch.stack(
            [x[:, 0] + self.dt * v * torch.cos(th), x[:, 1] + self.dt * v * torch.sin(th),
             th + self.dt * a[:, 1]], dim=1,
        )


class GripperState(str, Enum):
    """The gripper's discrete state."""

    OPEN = "open"
    CLOSED = "closed"


@dataclass(frozen=True)
class EndEffectorConfig:
    """Limits of the end-effector model.

    Args:
        dt: control period, s (0.02 for a 50 Hz loop).
        v_max: speed limit per axis, m/s (|v|_inf <= v_max).
        accel_limit: None for a velocity-command model (state p (3), action v (3)); a positive
            number, m/s^2, for an acceleration-command model (state [p, v] (6), action a (3))
            whose velocity is also kept within v_max.
        workspace_low, workspace_high: reachable box for the tool point, m.
    """

    dt: float = 0.02
    v_max: float = 0.5
    accel_limit: float | None = None
    workspace_low: tuple[float, float, float] = (-1.0, -1.0, 0.0)
    workspace_high: tuple[float, float, float] = (1.0, 1.0, 1.2)

    def __post_init__(self) -> None:
        for name in ("dt", "v_max"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
                value > 0 and math.isfinite(value)
            ):
                raise ControlError(
                    f"EndEffectorConfig.{name} must be a positive finite number, got {value!r}"
                )
        if self.accel_limit is not None and not (
            isinstance(self.accel_limit, (int, float)) and self.accel_limit > 0
            and math.isfinite(self.accel_limit)
        ):
            raise ControlError(
                f"EndEffectorConfig.accel_limit must be None (velocity commands) or a positive "
                f"number of m/s^2, got {self.accel_limit!r}"
            )
        lo, hi = np.asarray(self.workspace_low, float), np.asarray(self.workspace_high, float)
        if lo.shape != (3,) or hi.shape != (3,) or (lo >= hi).any():
            raise ControlError(
                f"workspace bounds must be two xyz triples with low < high, got "
                f"{self.workspace_low!r} and {self.workspace_high!r}"
            )


class EndEffectorKinematics(_Base):
    """The tool point under bounded velocity (or acceleration) commands; see the module doc.

    State: ``p`` (3) or ``[p, v]`` (6) with ``config.accel_limit``; action: ``v`` or ``a`` (3).
    The gripper and the held object are not part of the continuous state: pass them with
    :meth:`robot_state` when building signals.
    """

    def __init__(self, config: EndEffectorConfig = EndEffectorConfig()) -> None:
        if not isinstance(config, EndEffectorConfig):
            raise ControlError(
                f"expected an EndEffectorConfig, got {type(config).__name__}"
            )
        self.config = config
        self.dt = float(config.dt)
        lo, hi = np.asarray(config.workspace_low, float), np.asarray(config.workspace_high, float)
        self._m = 3
        if config.accel_limit is None:
            self._n = 3
            self._alow, self._ahigh = np.full(3, -config.v_max), np.full(3, config.v_max)
            self._slow, self._shigh = lo, hi
        else:
            self._n = 6
            self._alow = np.full(3, -config.accel_limit)
            self._ahigh = np.full(3, config.accel_limit)
            self._slow = np.concatenate([lo, np.full(3, -config.v_max)])
            self._shigh = np.concatenate([hi, np.full(3, config.v_max)])

    @property
    def velocity_command(self) -> bool:
        """True when actions are velocities (no acceleration state)."""
        return self._n == 3

    def step(self, x: Tensor, a: Tensor) -> Tensor:
        dt = self.dt
        if self._n == 3:
            return x + dt * a
        p, v = x[:, :3], x[:, 3:]
        return torch.cat([p + dt * v + 0.5 * dt * dt * a, v + dt * a], dim=1)

    def rollout(self, x0: Tensor, actions: Tensor) -> Tensor:
        if self._n != 3:
            return super().rollout(x0, actions)
        if actions.ndim != 3 or actions.shape[-1] != 3:
            raise ControlError(f"actions must have shape (B, H, 3), got {tuple(actions.shape)}")
        x0 = x0.to(actions.dtype).expand(actions.shape[0], 3)
        steps = torch.cumsum(actions * self.dt, dim=1)
        return torch.cat([x0.unsqueeze(1), x0.unsqueeze(1) + steps], dim=1)

    def positions(self, states: Tensor) -> Tensor:
        """End-effector positions ``(..., 3)`` of states ``(..., n)``."""
        return states[..., :3]

    def velocities(self, states: Tensor, actions: Tensor | None = None) -> Tensor:
        """End-effector velocities ``(..., 3)``.

        For the velocity model the velocity at sample k is the command a_k (zero after the
        last command); pass the actions ``(B, H, 3)`` with states ``(B, H + 1, 3)``.
        """
        if self._n == 6:
            return states[..., 3:]
        if actions is None:
            return torch.zeros_like(states)
        pad = torch.zeros_like(actions[:, :1])
        return torch.cat([actions, pad], dim=1)

    def robot_state(self, states: Tensor, actions: Tensor | None = None, *,
                    gripper: GripperState = GripperState.OPEN, open_width: float = 0.08,
                    held: str | None = None):
        """A :class:`stepstl.world.state.RobotState` of predicted samples, for predicate signals.

        Args:
            states: ``(B, T, n)``; actions: ``(B, T - 1, 3)`` for the velocity model.
            gripper: the discrete gripper state (constant over a prediction).
            open_width: gripper width when open, m (0 when closed).
            held: the held entity's name; its centre is the end-effector point.
        """
        from stepstl.world.state import RobotState

        pos = self.positions(states)
        width = open_width if gripper == GripperState.OPEN else 0.0
        return RobotState(
            ee_position=pos, ee_velocity=self.velocities(states, actions),
            gripper_width=torch.full(pos.shape[:-1], width, dtype=pos.dtype), held=held,
        )


__all__ = [
    "DoubleIntegrator",
    "Dynamics",
    "EndEffectorConfig",
    "EndEffectorKinematics",
    "GripperState",
    "LinearDynamics",
    "Unicycle",
]
