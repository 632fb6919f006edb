"""Executors (what turns an observation into an action) and the switching hook.

An executor implements :class:`Executor`: ``start`` when a subtask (or a switch to it) begins,
then ``act`` once per control step. Actions are the environment's velocity command
``(5,) = [vx, vy, vz, yaw_rate, gripper_width]``.

:class:`MpcExecutor` runs STL-guided MPC (:mod:`stepstl.control`) on the end-effector kinematics
with the subtask's formula and channels, the other entities frozen at the current observation
(re-bound every step); the gripper is a discrete action decided by the skill's precondition:
for a goal ``holding.<object>`` the jaws turn onto the object's faces and close once the tool
is within ``grasp_distance`` of its centre (the arm holds still while they close); for a goal
``released.<object>`` they open once every other goal channel has ``release_margin``. The MPC's
model takes that release as given (a held object's ``released`` channel is predicted at
``+tolerance``), so the placement channels, not a constant, shape the plan.

:class:`SwitchRule` / :class:`Switcher`: a subtask names a primary executor and a fallback; the
fallback takes over when a trigger channel's margin falls below a threshold, and hands back once
a hand-back channel (a region reached) is non-negative.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any, Protocol, runtime_checkable

import numpy as np

from stepstl.compiler.plan import PlanSubtask
from stepstl.errors import RuntimeLoopError
from stepstl.predicates.library import grasp_point
from stepstl.stl.ast import Always, And, Formula, Predicate
from stepstl.world.scene import Scene
from stepstl.world.state import RobotState


@runtime_checkable
class Executor(Protocol):
    """What the loop drives. ``past`` holds the samples already recorded for the subtask
    (``{channel: (P,)}``; empty at a subtask start, filled when switched to mid-subtask)."""

    def start(self, subtask: PlanSubtask, formula: Formula,
              past: Mapping[str, np.ndarray]) -> None: ...

    def act(self, scene: Scene, state: RobotState, subtask: PlanSubtask,
            step: int) -> np.ndarray: ...


@dataclass(frozen=True)
class MpcExecutorConfig:
    """Settings of :class:`MpcExecutor`.

    Args:
        horizon: MPC horizon H, steps.
        v_max: speed limit per axis of the planning model, m/s (keep it under the simulator's
            ``max_speed`` so that the plant can follow).
        robustness_weight, action_weight, beta: objective weights (see
            :class:`stepstl.control.CostConfig`).
        grasp_distance: the gripper closes on an object to hold once the end effector is this
            close to its centre, m, and the jaws are aligned with its faces.
        release_margin: the gripper opens to release once every other goal channel has at
            least this margin, m (inside the tolerance, so the drop stays within it); or,
            once the arm has been still for ``settle_steps`` control steps, at any positive
            margin.
        yaw_rate: yaw-rate limit used to align the jaws with an object to pick, rad/s.
        home_yaw: the tool's yaw when the executor is built (the environment's reset yaw).
        seed: optimizer seed.
        safety_margin: constraint tightening, in signal units: the MPC plans every invariant
            constraint clause (avoid, safe_height, speed_limit: ``G(mu >= 0)``) as
            ``G(mu >= safety_margin)``, and the skill's guards with their predicted samples
            lowered by it, so that the arm's tracking error does not turn a plan that grazes a
            boundary into a monitored violation (the monitor checks ``mu >= 0``).
    """

    horizon: int = 20
    v_max: float = 0.25
    robustness_weight: float = 10.0
    action_weight: float = 1e-3
    beta: float = 200.0
    grasp_distance: float = 0.012
    release_margin: float = 0.005
    settle_steps: int = 15
    yaw_rate: float = 1.8
    home_yaw: float = 0.0
    seed: int = 0
    safety_margin: float = 0.004


class MpcExecutor:
    """STL-guided MPC on the end-effector velocity model; see the module docstring.

    The tool's yaw is not part of the signal: the executor integrates the yaw-rate commands it
    sends (from ``config.home_yaw``) and, while a subtask's goal is to hold an object, turns the
    jaws onto the object's faces (its yaw modulo 90 degrees). Use one executor per episode.

    Attributes:
        solve_times: wall time of every MPC solve, seconds (for reporting).
        last: the latest :class:`stepstl.control.SolveResult`.
    """

    def __init__(self, config: MpcExecutorConfig | None = None, *, dt: float = 0.02) -> None:
        from stepstl.control import EndEffectorConfig, EndEffectorKinematics

        config = MpcExecutorConfig() if config is None else config
        if not isinstance(config, MpcExecutorConfig):
            raise RuntimeLoopError(f"expected an MpcExecutorConfig, got {type(config).__name__}")
        self.config = config
        self.dt = float(dt)
        self.model = EndEffectorKinematics(EndEffectorConfig(dt=self.dt, v_max=config.v_max))
        self._mpc = None
        self._gripper: float | None = None
        self._still = 0
        self.yaw = float(config.home_yaw)
        self.solve_times: list[float] = []
        self.last = None

    def _mpc_config(self):
        from stepstl.control import CostConfig, LinearizedConfig, MPCConfig

        c = self.config
        return MPCConfig(
            horizon=c.horizon, optimizer="slp", seed=c.seed,
            cost=CostConfig(robustness_weight=c.robustness_weight,
                            action_weight=c.action_weight, beta=c.beta),
            linearized=LinearizedConfig(warm_iters=1, trust_region=0.5, spread_weight=0.05,
                                        floor_weight=1.0, drop_constant_rows=True,
                                        keep_margin=0.005),
        )

    def start(self, subtask: PlanSubtask, formula: Formula,
              past: Mapping[str, np.ndarray]) -> None:
        from stepstl.control import MPC

        if not np.isclose(subtask.dt, self.dt):
            raise RuntimeLoopError(
                f"the plan's dt is {subtask.dt:g} s but the MPC model runs at {self.dt:g} s; "
                "build MpcExecutor(dt=plan.dt)"
            )
        formula = tightened(formula, subtask, self.config.safety_margin)
        names = sorted(formula.signals())
        seen = {n: np.asarray(past[n], float) for n in names if n in past}
        self._mpc = MPC(self._model_for(subtask), formula, self._signals(subtask, None, None),
                        self._mpc_config())
        self._mpc.reset(past=seen if len(seen) == len(names) and seen else None)
        self._gripper = None
        self._still = 0  # control steps in a row the commanded speed has been ~0

    def _signals(self, subtask: PlanSubtask, scene: Scene | None, state: RobotState | None):
        import torch

        width = 0.0 if state is None else float(np.asarray(state.gripper_width))
        held = None if state is None else state.held
        offset = (0.0, 0.0, 0.0) if state is None else state.held_offset
        release = [n for n, inst in subtask.channels.items()
                   if inst.predicate == "released" and held is not None
                   and inst.kwargs["object"] == held]
        guarded = guard_channels(subtask)
        margin = self.config.safety_margin

        def signals(states, actions):
            p = states[..., :3]
            # velocity at predicted step k is action k; the held terminal sample has stopped
            v = torch.cat([actions[..., :3], torch.zeros_like(p[..., :1, :])], dim=-2)
            rs = RobotState(p, v, torch.full(p.shape[:-1], width, dtype=p.dtype), held=held,
                            held_offset=offset)
            out = dict(subtask.signals(rs, scene))
            # Releasing is the gripper's discrete action, not the planner's: the model assumes it
            # happens (as it will once the placement holds), so that the placement channels, not
            # a constant -tolerance, decide the plan. The current sample (index 0) keeps its
            # real value: it is what the MPC records as the past, and a past that pretended the
            # object was already let go would count an old near-miss as the goal reached.
            for name in release:
                tol = float(subtask.channels[name].kwargs["tolerance"])
                assumed = torch.full_like(out[name], tol)
                out[name] = torch.cat([out[name][..., :1], assumed[..., 1:]], dim=-1)
            # The skills' guards get the safety margin on their predicted samples only (the
            # user's invariants get it in the formula, see tightened): a recorded sample inside
            # a guard's margin must not cap every later plan's robustness.
            if margin:
                for name in guarded:
                    z = out[name]
                    out[name] = torch.cat([z[..., :1], z[..., 1:] - margin], dim=-1)
            return out

        return signals

    def act(self, scene: Scene, state: RobotState, subtask: PlanSubtask,
            step: int) -> np.ndarray:
        if self._mpc is None:
            raise RuntimeLoopError("MpcExecutor.act called before start(); the loop starts it")
        x = np.asarray(state.ee_position, dtype=np.float64).reshape(3)
        signals = self._signals(subtask, scene, state)
        result = self._mpc.solve(x, signals=signals)
        limit = self._speed_limit(subtask)
        if limit is not None:
            result = self._capped(result, x, signals, limit)
        self._mpc.commit(result)
        self.last = result
        self.solve_times.append(result.solve_time_s)
        yaw_rate, aligned = self._yaw_rate(scene, state, subtask)
        width = self._gripper_width(scene, state, subtask, aligned)
        self.yaw += yaw_rate * self.dt
        v = np.asarray(result.action, float)[:3]
        target = self._pick_target(state, subtask)
        if target is not None and width < 0.5 * float(scene.platform.gripper_max_width):
            v = np.zeros(3)  # the jaws are closing on the object: hold still until it is held
        elif target is not None and aligned < 0:
            # the jaws are still turning onto the faces: do not bring the fingertips down to
            # the object's top yet, or they land on it instead of beside it
            tips = float(np.asarray(state.ee_position)[2]) - scene.platform.finger_depth
            if tips < scene.get(target).top + 0.01:
                v = np.array([v[0], v[1], max(v[2], 0.0)])
        self._still = self._still + 1 if float(np.linalg.norm(v)) < 0.002 else 0
        return np.concatenate([v, [yaw_rate, width]])

    #: fraction of a speed limit the executor commands at most
    SPEED_FRACTION = 0.8

    def _capped(self, result, x: np.ndarray, signals, limit: float):
        """``result`` with every planned speed scaled under ``limit``.

        |v| <= limit is a cone that the LP's linearization cannot see from rest (the norm has
        no gradient at 0), so the plan may ask for more; the executor enforces the limit on the
        command and hands the MPC the capped plan and its sample, so that what it records as
        the past is what the arm did.
        """
        import torch

        acts = np.asarray(result.actions, float).copy()
        speed = np.linalg.norm(acts[:, :3], axis=1)
        over = speed > limit
        if not over.any():
            return result
        acts[over, :3] *= (limit / speed[over])[:, None]
        with torch.no_grad():
            a = torch.as_tensor(acts, dtype=torch.float64)[None]
            states = self._mpc.dynamics.rollout(torch.as_tensor(x, dtype=torch.float64)[None], a)
            now = signals(states, a)
        sample = {n: float(v[0, 0]) for n, v in now.items() if n in result.sample}
        return replace(result, action=acts[0].copy(), actions=acts,
                       states=states[0].numpy(), sample=sample)

    def _model_for(self, subtask: PlanSubtask):
        """The planning model: under a speed limit, a per-axis bound whose diagonal stays under
        it, so that the plan the MPC certifies is the one the arm flies (capping a plan after
        the solve would bend its path through what it was planned to pass beside)."""
        from stepstl.control import EndEffectorConfig, EndEffectorKinematics

        limit = self._speed_limit(subtask)
        if limit is None or limit / math.sqrt(3.0) >= self.config.v_max:
            return self.model
        return EndEffectorKinematics(EndEffectorConfig(dt=self.dt, v_max=limit / math.sqrt(3.0)))

    def _speed_limit(self, subtask: PlanSubtask) -> float | None:
        limits = [float(inst.kwargs["limit"]) for inst in subtask.channels.values()
                  if inst.predicate == "speed_below"]
        return self.SPEED_FRACTION * min(limits) if limits else None

    def _pick_target(self, state: RobotState, subtask: PlanSubtask) -> str | None:
        for c in subtask.clauses:
            if c.kind != "goal":
                continue
            for name in sorted(c.formula.signals()):
                inst = subtask.channels[name]
                if inst.predicate == "holding" and state.held != inst.kwargs["object"]:
                    return inst.kwargs["object"]
        return None

    def _yaw_rate(self, scene: Scene, state: RobotState,
                  subtask: PlanSubtask) -> tuple[float, float]:
        """Yaw rate toward the tool's wanted yaw, and the alignment margin (rad, >= 0: aligned).

        Picking: the jaws turn onto the object's faces. Placing beside a reference (a nonzero
        planar offset): the palm, long along the jaw axis (11.6 x 4.4 cm on the simulated arm),
        turns its long side across the offset direction, so that the narrow side faces the
        reference -- a cube set 2 cm from a mug's side would otherwise have the palm land on
        the mug.
        """
        obj = self._pick_target(state, subtask)
        if obj is not None:
            period = math.pi / 2 if scene.get(obj).geometry.shape == "box" else 2 * math.pi
            oyaw = scene.get(obj).pose.yaw
        else:
            m = subtask.motion
            if (m is None or m.reference is None or state.held is None
                    or math.hypot(m.offset[0], m.offset[1]) < 1e-6):
                return 0.0, 0.0
            period = math.pi  # the palm is symmetric under a half turn
            oyaw = math.atan2(m.offset[1], m.offset[0]) + math.pi / 2
        target = oyaw + round((self.yaw - oyaw) / period) * period
        err = target - self.yaw
        rate = float(np.clip(err / self.dt, -self.config.yaw_rate, self.config.yaw_rate))
        return rate, 0.05 - abs(err)

    def _gripper_width(self, scene: Scene, state: RobotState, subtask: PlanSubtask,
                       aligned: float = 0.0) -> float:
        """The skill's discrete gripper action: close on the object to pick once within
        ``grasp_distance`` of it; open to release once every other goal channel holds."""
        from stepstl.control import GripperState, gripper_command

        open_w = float(scene.platform.gripper_max_width)
        if self._gripper is None:
            self._gripper = float(np.asarray(state.gripper_width))
        current = GripperState.CLOSED if self._gripper < 0.5 * open_w else GripperState.OPEN
        goal = [c for c in subtask.clauses if c.kind == "goal"]
        goal_names = sorted(set().union(*(c.formula.signals() for c in goal))) if goal else []
        sample = None
        for name in goal_names:
            inst = subtask.channels[name]
            obj = inst.kwargs.get("object")
            if inst.predicate == "holding" and state.held != obj:
                p = np.asarray(state.ee_position, float).reshape(3)
                d = float(np.linalg.norm(p - np.asarray(grasp_point(obj, scene))))
                current = gripper_command(current, GripperState.CLOSED,
                                          min(self.config.grasp_distance - d, aligned))
            elif inst.predicate == "released" and state.held == obj:
                if sample is None:
                    sample = subtask.signals(state, scene)
                others = [float(sample[n]) for n in goal_names
                          if subtask.channels[n].predicate not in ("released", "holding")]
                least = min(others) if others else 0.0
                if self._still >= self.config.settle_steps and least > 0.0:
                    # the arm has settled with the placement holding, if by less than the
                    # release margin (another clause is the bottleneck): let go where it is
                    least = max(least, self.config.release_margin)
                current = gripper_command(current, GripperState.OPEN,
                                          least - self.config.release_margin)
        self._gripper = 0.0 if current is GripperState.CLOSED else open_w
        return self._gripper


#: Clause kinds whose invariants (``G``) the MPC plans with a safety margin in the formula: the
#: user's constraints (the skills' guards get it on predicted samples, see guard_channels).
INVARIANT_KINDS = ("avoid", "safe_height", "speed_limit", "max_height")


def guard_channels(subtask: PlanSubtask) -> tuple[str, ...]:
    """Channels read by the skill's own guard clauses (``G(mu >= 0)``), which the MPC plans
    with a safety margin on the predicted samples."""
    names: dict[str, None] = {}
    for clause in subtask.clauses:
        if clause.kind == "guard":
            names.update(dict.fromkeys(sorted(clause.formula.signals())))
    return tuple(names)


def tightened(formula: Formula, subtask: PlanSubtask, margin: float) -> Formula:
    """``formula`` (the subtask's, on its own clock) with each invariant clause
    ``G[a,b](mu >= c)`` raised to ``G[a,b](mu >= c + margin)``; other clauses unchanged."""
    if margin == 0:
        return formula
    parts = formula.args if len(subtask.clauses) > 1 and isinstance(formula, And) else (formula,)
    if len(parts) != len(subtask.clauses):
        return formula
    out = []
    for part, clause in zip(parts, subtask.clauses):
        if (clause.kind in INVARIANT_KINDS and isinstance(part, Always)
                and isinstance(part.arg, Predicate)):
            pred = part.arg
            shift = margin if pred.op in (">=", ">") else -margin
            part = Always(replace(pred, threshold=pred.threshold + shift), part.lo, part.hi)
        out.append(part)
    return out[0] if len(out) == 1 else And(tuple(out))


@dataclass(frozen=True)
class SwitchRule:
    """Executor switching for one subtask.

    Args:
        primary: executor that starts the subtask.
        fallback: executor that takes over when the trigger fires.
        trigger: channel (or channels: the least margin counts) whose margin (the named
            constraint's predicate) is watched.
        below: the fallback takes over when ``trigger``'s margin < ``below`` (m).
        hand_back: channel whose margin >= ``reached`` marks the region that hands the subtask
            back to the primary (None: the fallback keeps it).
        reached: threshold of ``hand_back``.
        rearm: hysteresis: after a hand-back the trigger re-arms once its margin is back at or
            above ``below + rearm`` (m).
    """

    primary: str
    fallback: str
    trigger: str | tuple[str, ...]
    below: float = 0.0
    hand_back: str | None = None
    reached: float = 0.0
    rearm: float = 0.0

    def __post_init__(self) -> None:
        if self.primary == self.fallback:
            raise RuntimeLoopError(
                f"SwitchRule: primary and fallback are both {self.primary!r}; name two executors"
            )
        for name in ("below", "reached", "rearm"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise RuntimeLoopError(f"SwitchRule.{name} must be a finite number, got {v!r}")
        if self.rearm < 0:
            raise RuntimeLoopError(f"SwitchRule.rearm must be >= 0 m, got {self.rearm}")
        if not self.triggers:
            raise RuntimeLoopError("SwitchRule.trigger names no channel; give one or more")

    @property
    def triggers(self) -> tuple[str, ...]:
        """The trigger channels."""
        return (self.trigger,) if isinstance(self.trigger, str) else tuple(self.trigger)


@dataclass
class Switcher:
    """The switching state machine of one subtask: ``update(sample)`` returns the executor to
    use for this step and whether it just changed. After a hand-back the trigger stays disarmed
    until its least margin is back at or above ``below + rearm`` (hysteresis).

    Attributes:
        blame: ``(channel, margin)`` of the least trigger margin at the last update.
    """

    rule: SwitchRule
    current: str = field(init=False)
    handed_back: bool = field(default=False, init=False)
    armed: bool = field(default=True, init=False)
    blame: tuple[str, float] = field(default=("", math.nan), init=False)

    def __post_init__(self) -> None:
        self.current = self.rule.primary

    def update(self, sample: Mapping[str, Any]) -> tuple[str, str | None]:
        """Returns ``(executor, why)``; ``why`` is None when nothing changed, else
        ``"trigger"`` or ``"hand_back"``."""
        r = self.rule
        for name in (*r.triggers, r.hand_back):
            if name is not None and name not in sample:
                raise RuntimeLoopError(
                    f"SwitchRule names channel {name!r}, which this subtask does not have; "
                    f"channels: {', '.join(sorted(sample))}"
                )
        channel = min(r.triggers, key=lambda n: float(sample[n]))
        margin = float(sample[channel])
        self.blame = (channel, margin)
        if self.current == r.primary:
            if not self.armed:
                # hysteresis: after a hand-back the trigger re-arms only once its channel has
                # recovered, or a hand-back inside the trigger zone would flip straight back
                self.armed = margin >= r.below + r.rearm
            elif margin < r.below:
                self.current = r.fallback
                return self.current, "trigger"
        elif r.hand_back is not None and float(sample[r.hand_back]) >= r.reached:
            self.current = r.primary
            self.handed_back = True
            self.armed = margin >= r.below + r.rearm
            self.blame = (r.hand_back, float(sample[r.hand_back]))
            return self.current, "hand_back"
        return self.current, None
