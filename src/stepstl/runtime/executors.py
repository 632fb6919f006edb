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

import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any, Protocol, runtime_checkable

import numpy as np

from stepstl.compiler.plan import PlanSubtask
from stepstl.errors import RuntimeLoopError
from stepstl.predicates.library import grasp_point, set_down_level
from stepstl.stl.ast import Always, And, Eventually, Formula, Predicate
from stepstl.world.scene import Scene
from stepstl.world.state import RobotState

log = logging.getLogger(__name__)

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
        invariant_margin: the same for the user's invariant clauses (avoid, safe_height,
            speed_limit, max_height), which the MPC plans as ``G(mu >= invariant_margin)``:
            larger than the guards' margin, because a carry that hugs a safe height while its
            set-down pulls it down loses up to about 5 mm to tracking, and the user's
            constraints are what the run is judged on.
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
    invariant_margin: float = 0.004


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
        formula = tightened(formula, subtask, self.config.invariant_margin)
        self._release_from = release_from(formula, subtask)
        formula = arrive_early(formula, subtask, self._release_from)
        names = sorted(formula.signals())
        seen = {n: np.asarray(past[n], float) for n in names if n in past}
        self._mpc = MPC(self._model_for(subtask), formula, self._signals(subtask, None, None),
                        self._mpc_config())
        self._mpc.reset(past=seen if len(seen) == len(names) and seen else None)
        self._begin(self._release_from)

    def _begin(self, release: int) -> None:
        """Reset the per-subtask state of the executor's own phases (set-down, departure,
        jaw axis, detour); the release may happen from local step ``release`` on."""
        self._release_from = release
        self._gripper = None
        self._still = 0  # control steps in a row the commanded speed has been ~0
        self._descending = False  # the set-down's final descent onto the target has begun
        self._palm: tuple[float | None] | None = None  # the set-down's palm yaw, chosen once
        self._depart = True  # until the open gripper has risen clear of what it let go of
        self._depart_steps = 0
        self._jaw = None  # (object, quarter turns) of the pick's jaw axis, chosen once
        self._progress: list[float] = []  # distance to the target per step (stall detection)
        self._detour_left = 0
        self._detour_block: str | None = None
        self._detour_sense = 1.0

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
        # the set-down is the executor's final phase (see _set_down): over another entity's
        # footprint the MPC plans with set_down held at its current value, so that the goal
        # does not pull the carried object down while it passes over others (a carry hugging
        # a safe height on its way down over a mug lost several millimetres to tracking there)
        down = [n for n, inst in subtask.channels.items()
                if inst.predicate == "set_down" and held is not None
                and inst.kwargs["object"] == held]
        m = subtask.motion
        target = None
        if down and scene is not None and m is not None and m.moves == held:
            target = planar_target(m, scene)

        # footprints the carried object must not be pulled down over: every entity with a
        # height but the object itself and what it is set down on
        over = []
        if target is not None:
            keep = {held} | {subtask.channels[n].kwargs.get("support") for n in down}
            body = scene.get(held).geometry.radius if held in scene else 0.0
            over = [(e.position[0], e.position[1], e.geometry.radius + body)
                    for e in scene.entities if e.name not in keep and e.geometry.height > 0]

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
            if target is not None and over:
                xy = p[..., :2] + torch.as_tensor(offset[:2], dtype=p.dtype)
                far = torch.zeros(xy.shape[:-1], dtype=torch.bool)
                for cx, cy, r in over:
                    c = torch.as_tensor((cx, cy), dtype=p.dtype)
                    far = far | (torch.linalg.vector_norm(xy - c, dim=-1) < r)
                for name in down:
                    # far: the current sample's value (no pull down, and no step at the edge
                    # of the near zone for a plan that arrives at the same height)
                    z = out[name]
                    z2 = torch.where(far, z[..., :1].expand_as(z), z)
                    out[name] = torch.cat([z[..., :1], z2[..., 1:]], dim=-1)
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
        rise = self._departure(scene, state)
        down = self._set_down(scene, state, subtask, x)
        detour = (None if rise is not None or down is not None
                  else self._detour(scene, state, subtask, x))
        if down is not None:
            # over the target: straight down to just above what it is set on (see _set_down)
            acts = np.asarray(result.actions, float).copy()
            acts[0, :3] = down
            if limit is not None:
                acts[0, :3] *= min(1.0, limit / max(float(np.linalg.norm(down)), 1e-9))
            result = self._replaced(result, x, signals, acts)
        elif detour is not None:
            # stalled behind something the guards keep it out of: go round it (see _detour)
            acts = np.asarray(result.actions, float).copy()
            acts[0, :2] = detour
            # and up, over what is beside the way round (the guards allow passing above)
            acts[0, 2] = max(float(acts[0, 2]),
                             0.5 * float(np.linalg.norm(detour)) if self._low(scene, state, x)
                             else 0.0)
            if limit is not None:
                acts[0, :3] *= min(1.0, limit / max(float(np.linalg.norm(acts[0, :3])), 1e-9))
            result = self._replaced(result, x, signals, acts)
        elif rise is not None:
            # a vertical departure first: the fingers come up out of a bowl or from beside the
            # object just set down before the plan's sideways motion can catch either
            acts = np.asarray(result.actions, float).copy()
            acts[0, :3] = (0.0, 0.0, rise if limit is None else min(rise, limit))
            result = self._replaced(result, x, signals, acts)
        else:
            eager = self._eager(result, state, subtask)
            if eager is not None:
                result = self._replaced(result, x, signals, eager)
            if limit is not None:
                result = self._capped(result, x, signals, limit)
        self._mpc.commit(result)
        self.last = result
        self.solve_times.append(result.solve_time_s)
        yaw_rate, aligned = self._yaw_rate(scene, state, subtask)
        width = self._gripper_width(scene, state, subtask, aligned, step)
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

        acts = np.asarray(result.actions, float).copy()
        speed = np.linalg.norm(acts[:, :3], axis=1)
        over = speed > limit
        if not over.any():
            return result
        acts[over, :3] *= (limit / speed[over])[:, None]
        return self._replaced(result, x, signals, acts)

    def _replaced(self, result, x: np.ndarray, signals, acts: np.ndarray):
        """``result`` with the plan ``acts`` ``(H, m)``: its rollout and current sample."""
        import torch

        with torch.no_grad():
            a = torch.as_tensor(acts, dtype=torch.float64)[None]
            states = self._mpc.dynamics.rollout(torch.as_tensor(x, dtype=torch.float64)[None], a)
            now = signals(states, a)
        sample = {n: float(v[0, 0]) for n, v in now.items() if n in result.sample}
        return replace(result, action=acts[0].copy(), actions=acts,
                       states=states[0].numpy(), sample=sample)

    #: clearance the fingertips rise to above what they let go of before moving sideways, m
    DEPART_CLEARANCE = 0.015
    #: longest departure, control steps (beside something taller than the arm can rise over)
    DEPART_MAX_STEPS = 40

    def _departure(self, scene: Scene, state: RobotState) -> float | None:
        """Upward speed while the open, empty gripper still has to rise (None: done).

        The departure lasts from the subtask start until the fingertips are
        ``DEPART_CLEARANCE`` above every entity whose footprint they are over or beside (the
        object just released, the bowl it is in); it never starts again in the subtask.
        """
        if not self._depart:
            return None
        self._depart_steps += 1
        if self._depart_steps > self.DEPART_MAX_STEPS:
            self._depart = False
            return None
        open_w = float(scene.platform.gripper_max_width)
        if state.held is not None or float(np.asarray(state.gripper_width)) < 0.5 * open_w:
            self._depart = False
            return None
        p = np.asarray(state.ee_position, float).reshape(3)
        tips = p[2] - scene.platform.finger_depth
        reach = 0.5 * open_w + 0.01  # the open jaws and their pads
        need = max((e.top for e in scene.entities if e.geometry.height > 0
                    and math.hypot(p[0] - e.position[0], p[1] - e.position[1])
                    < e.geometry.radius + reach), default=-math.inf)
        if tips >= need + self.DEPART_CLEARANCE:
            self._depart = False
            return None
        return self.SPEED_FRACTION * self.config.v_max

    #: a plan "idles" while its commanded speed is under this fraction of v_max, and it does
    #: not rise faster than IDLE_RISE (m/s)
    IDLE_FRACTION = 0.3
    IDLE_RISE = 0.005

    def _eager(self, result, state: RobotState, subtask: PlanSubtask) -> np.ndarray | None:
        """The plan with its idle prefix cut out, or None when it has none.

        Carrying an object to a target, the subtask's formula is time-invariant over the
        horizon (guards ``G[0,b]`` and a goal ``F[0,b]`` whose window reaches past it, see
        arrive_early): a plan that waits and then hurries reaches the goal with the same
        robustness as one that goes at once, so the MPC can park at the distance it can just
        cover in one horizon and re-plan the same wait every step (procrastination). The same
        path flown without the wait passes through the same states, so it keeps every guard
        and arrives sooner: the executor flies that one.
        """
        m = subtask.motion
        if state.held is None or m is None or m.moves != state.held:
            return None
        acts = np.asarray(result.actions, float)
        speed = np.linalg.norm(acts[:, :3], axis=1)
        fast = np.flatnonzero(speed >= self.IDLE_FRACTION * self.config.v_max)
        if fast.size == 0 or fast[0] == 0:
            return None
        k = int(fast[0])
        if float(np.max(acts[:k, 2])) > self.IDLE_RISE:
            return None  # a slow rise first (over what it passes): part of the path, not idling
        return np.concatenate([acts[k:], np.zeros_like(acts[:k])])

    #: the set-down's final descent starts with the carried object this close to the target
    #: in the table plane (and stops, hysteresis, beyond twice that), m
    DESCENT_NEAR = 0.012
    #: ... comes down only while within this of it (the planar error is corrected first), m
    DESCENT_ALIGNED = 0.004
    #: ... and stops with the object's bottom this far above what it is set on, m (above the
    #: carry guard's 3 mm table clearance: the release then drops it a few millimetres)
    DESCENT_HOVER = 0.006
    #: after letting go, the open jaws are centred on the object to this before rising, m
    RETREAT_CENTRED = 0.004
    #: ... at most this fast, m/s, with this gain on the remaining planar error and height, 1/s
    DESCENT_SPEED = 0.06
    DESCENT_GAIN = 4.0

    def _set_down(self, scene: Scene, state: RobotState, subtask: PlanSubtask,
                  x: np.ndarray) -> np.ndarray | None:
        """Velocity ``(3,)`` of the set-down's final descent, or None.

        The MPC maximises the least margin of the placement, so near the target it balances
        the goal's ``set_down`` (bottom near the support) against the carry guard's table
        clearance (plus its safety margin) and hovers where both hold by a few millimetres,
        often less than the release margin. Once the carried object is within
        ``DESCENT_NEAR`` of the target, the executor takes over: it corrects the planar error,
        comes straight down to ``DESCENT_HOVER`` above the surface (the table, a plate's top,
        a receptacle's floor, a stack's top face) and holds there; the release (gated by the
        goal channels and the window's not_before hold) then lets go from a few millimetres.
        """
        held = state.held
        m = subtask.motion
        if held is None and self._descending and m is not None and m.moves in scene:
            # let go: retreat straight up until the fingertips clear what was set down (the
            # open jaws beside it would catch it on a sideways move, and hide it from a camera)
            tips = float(x[2]) - scene.platform.finger_depth
            obj = scene.get(m.moves)
            if tips < obj.top + self.DEPART_CLEARANCE:
                # an object gripped off-centre sits against one open jaw: centre the jaws on
                # it first, or that jaw drags it up and tips it over
                d = np.asarray(obj.position[:2], float) - x[:2]
                if float(np.linalg.norm(d)) > self.RETREAT_CENTRED:
                    v = self.DESCENT_GAIN * d
                    fast = float(np.linalg.norm(v))
                    if fast > self.DESCENT_SPEED:
                        v *= self.DESCENT_SPEED / fast
                    return np.array([v[0], v[1], 0.0])
                return np.array([0.0, 0.0, self.DESCENT_SPEED])
            self._descending = False
            return None
        if held is None or m is None or m.moves != held or held not in scene:
            self._descending = False
            return None
        level = self._set_down_level(scene, subtask, held)
        if level is None:
            return None
        target = planar_target(m, scene)
        if target is None:
            return None
        offset = np.asarray(state.held_offset, float)
        err = target - (x[:2] + offset[:2])
        dist = float(np.linalg.norm(err))
        if dist > (2.0 if self._descending else 1.0) * self.DESCENT_NEAR:
            self._descending = False
            return None
        self._descending = True
        bottom = float(x[2] + offset[2]) - 0.5 * scene.get(held).geometry.height
        gap = bottom - level - self.DESCENT_HOVER
        vz = -min(self.DESCENT_SPEED, self.DESCENT_GAIN * gap) if dist < self.DESCENT_ALIGNED \
            else 0.0
        if gap < 0:
            vz = min(self.DESCENT_SPEED, -self.DESCENT_GAIN * gap)  # below the hover: back up
        vxy = self.DESCENT_GAIN * err
        fast = float(np.linalg.norm(vxy))
        if fast > self.DESCENT_SPEED:
            vxy *= self.DESCENT_SPEED / fast
        v = np.array([vxy[0], vxy[1], vz])
        if not self._keeps_clauses(scene, state, subtask, x, v):
            self._descending = False
            return None  # the descent would break a guard or invariant: the MPC goes on
        return v

    def _keeps_clauses(self, scene: Scene, state: RobotState, subtask: PlanSubtask,
                       x: np.ndarray, v: np.ndarray) -> bool:
        """Whether moving at ``v`` for one step keeps every guard and invariant channel
        (avoid, safe height, the carry guards) above the safety margin, or no lower than it
        is now: the executor's own phases answer to the same clauses as the MPC."""
        names = sorted({n for c in subtask.clauses if c.kind == "guard" or c.kind in
                        INVARIANT_KINDS for n in c.formula.signals()})
        if not names:
            return True
        nxt = replace(state, ee_position=np.asarray(x, float) + v * self.dt)
        now, then = subtask.signals(state, scene), subtask.signals(nxt, scene)
        margin = self.config.safety_margin
        return all(float(then[n]) >= min(float(now[n]), margin) for n in names
                   if n in then and n in now)

    @staticmethod
    def _set_down_level(scene: Scene, subtask: PlanSubtask, held: str) -> float | None:
        """Height of the surface the subtask sets ``held`` down on, from its goal's
        ``set_down`` (or a stack's ``on_top_of``) channel; None when it sets nothing down."""
        for c in subtask.clauses:
            if c.kind != "goal":
                continue
            for name in sorted(c.formula.signals()):
                inst = subtask.channels[name]
                kw = inst.kwargs
                if inst.predicate == "set_down" and kw.get("object") == held:
                    support = kw.get("support")
                    if support is not None and support not in scene:
                        return None
                    return set_down_level(scene, support, float(kw.get("rest") or 0.0))
                if (inst.predicate == "on_top_of" and kw.get("subject") == held
                        and kw.get("reference") in scene):
                    return float(scene.get(kw["reference"]).top)
        return None

    #: a carry counts as stalled when its distance to the target has not shrunk by
    #: STALL_PROGRESS over STALL_STEPS control steps (while farther than STALL_NEAR)
    STALL_STEPS = 25
    STALL_PROGRESS = 0.005
    STALL_NEAR = 0.02
    #: longest detour, control steps, and its speed as a fraction of v_max
    DETOUR_STEPS = 100
    DETOUR_SPEED = 0.6

    def _detour(self, scene: Scene, state: RobotState, subtask: PlanSubtask,
                x: np.ndarray) -> np.ndarray | None:
        """A planar velocity ``(2,)`` round the entity that blocks a stalled move, or None.

        The MPC is local: with the target straight behind an entity a guard keeps the carried
        object out of (a cube to set left of a mug it approaches from the right), the plan
        presses on the guard's boundary and stops. When the distance to the target has not
        shrunk by ``STALL_PROGRESS`` for ``STALL_STEPS``, the executor circles the nearest
        entity the moving body is beside -- on the side that faces the target, unless that
        side is crowded -- until the straight line to the target passes clear of it (at most
        ``DETOUR_STEPS``); then the MPC resumes from there.
        """
        m = subtask.motion
        if m is None or m.reference is None:
            return None
        ref = scene.get(m.reference).position
        target = np.array([ref[0] + m.offset[0], ref[1] + m.offset[1]])
        p = x[:2] + (np.asarray(state.held_offset, float)[:2] if state.held else 0.0)
        d = float(np.linalg.norm(target - p))
        own = {m.moves, state.held}
        body = (scene.get(state.held).geometry.radius if state.held
                else scene.platform.ee_radius)
        if self._detour_left > 0 and self._detour_block in scene:
            block = scene.get(self._detour_block)
            c = np.asarray(block.position[:2], float)
            # clear by 1 cm, or by what the target itself is (set beside the blocker)
            need = min(block.geometry.radius + body + 0.01,
                       float(np.linalg.norm(target - c)) - 0.002)
            if _segment_gap(p, target, c) > need:
                self._detour_left = 0  # the way is clear: the MPC takes over
                self._progress.clear()
                return None
            self._detour_left -= 1
            return self._round(p, c, block.geometry.radius + body, self._detour_sense)
        self._progress.append(d)
        if len(self._progress) <= self.STALL_STEPS or d < self.STALL_NEAR:
            return None
        if self._progress[-self.STALL_STEPS - 1] - d >= self.STALL_PROGRESS:
            return None
        near = [(float(np.linalg.norm(p - np.asarray(e.position[:2]))) - e.geometry.radius
                 - body, e) for e in scene.entities
                if e.name not in own and e.geometry.height > 0]
        near = [(gap, e) for gap, e in near if gap < 0.02]
        if not near:
            return None
        _, block = min(near, key=lambda g: g[0])
        c = np.asarray(block.position[:2], float)
        out = (p - c) / max(float(np.linalg.norm(p - c)), 1e-9)
        sense = 1.0 if float(np.array([-out[1], out[0]]) @ (target - p)) >= 0 else -1.0
        reach = 0.1

        def room(sign: float) -> float:
            """Least footprint gap to the others 10 cm along the way round."""
            q = p + reach * sign * np.array([-out[1], out[0]])
            return min((float(np.linalg.norm(q - np.asarray(e.position[:2])))
                        - e.geometry.radius - body for e in scene.entities
                        if e.name not in own and e.name != block.name and e.geometry.height > 0),
                       default=math.inf)

        if room(sense) < 0.0 and room(-sense) > room(sense):
            sense = -sense  # the side toward the target is crowded: the other way round
        self._detour_block, self._detour_sense = block.name, sense
        self._detour_left = self.DETOUR_STEPS - 1
        self._progress.clear()
        log.debug("stalled %.3f m from the target beside %s: detour", d, block.name)
        return self._round(p, c, block.geometry.radius + body, sense)

    def _round(self, p: np.ndarray, c: np.ndarray, radius: float, sense: float) -> np.ndarray:
        """Velocity ``(2,)`` circling ``c`` in the ``sense`` of rotation, easing outward while
        closer than 1 cm to ``radius``."""
        r = float(np.linalg.norm(p - c))
        out = (p - c) / max(r, 1e-9)
        v = sense * np.array([-out[1], out[0]])
        if r < radius + 0.01:
            v = v + 0.5 * out
        n = float(np.linalg.norm(v))
        if n < 1e-9:  # exactly over the blocker's centre: no way round is defined, go +x
            v, n = np.array([1.0, 0.0]), 1.0
        return self.DETOUR_SPEED * self.config.v_max * v / n

    def _low(self, scene: Scene, state: RobotState, x: np.ndarray) -> bool:
        """Whether the lowest point carried (or the fingertips) is under 2 cm above the tops
        of the entities within 10 cm."""
        tips = float(x[2]) - scene.platform.finger_depth
        low = tips
        if state.held is not None:
            held = scene.get(state.held)
            low = min(low, float(x[2] + state.held_offset[2]) - 0.5 * held.geometry.height)
        tops = [e.top for e in scene.entities if e.name != state.held and e.geometry.height > 0
                and math.hypot(x[0] - e.position[0], x[1] - e.position[1])
                < e.geometry.radius + 0.1]
        return bool(tops) and low < max(tops) + 0.02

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
            if period < math.pi:
                # of the two jaw axes along the faces, the one whose open fingers land
                # clear of the neighbours, chosen once (as turns of the object's own yaw)
                if self._jaw is None or self._jaw[0] != obj:
                    self._jaw = (obj, self._jaw_turns(scene, obj, oyaw, period))
                target = oyaw + self._jaw[1] * period
                err = target - self.yaw
                rate = float(np.clip(err / self.dt, -self.config.yaw_rate,
                                     self.config.yaw_rate))
                return rate, 0.05 - abs(err)
        else:
            m = subtask.motion
            if m is None or state.held is None or m.moves != state.held:
                return 0.0, 0.0
            period = math.pi  # the palm is symmetric under a half turn
            oyaw = self._palm_yaw(scene, state, subtask)
            if oyaw is None:
                if m.reference is None or math.hypot(m.offset[0], m.offset[1]) < 1e-6:
                    return 0.0, 0.0
                oyaw = math.atan2(m.offset[1], m.offset[0]) + math.pi / 2
        target = oyaw + round((self.yaw - oyaw) / period) * period
        err = target - self.yaw
        rate = float(np.clip(err / self.dt, -self.config.yaw_rate, self.config.yaw_rate))
        return rate, 0.05 - abs(err)

    #: the palm's yaw at a set-down keeps at least this gap to tall neighbours when it can, m
    PALM_GAP = 0.015

    def _palm_yaw(self, scene: Scene, state: RobotState, subtask: PlanSubtask) -> float | None:
        """The tool yaw at which the palm, set down over the target, clears the neighbours
        whose tops reach its height (a mug beside a cube set on the table), chosen once per
        subtask: the yaw nearest the current one whose gap is at least ``PALM_GAP``, else the
        one with the largest gap; None when the platform has no palm or nothing reaches it."""
        if self._palm is not None:
            return self._palm[0]
        palm = scene.platform.palm
        held = state.held
        m = subtask.motion
        level = self._set_down_level(scene, subtask, held) if held in scene else None
        if palm is None or level is None or m is None:
            return None
        c = planar_target(m, scene)
        if c is None:
            return None
        half_len, half_w, above = palm
        obj = scene.get(held)
        bottom = (level + self.DESCENT_HOVER + 0.5 * obj.geometry.height
                  - float(state.held_offset[2]) + above)  # palm bottom at the set-down
        tall = [e for e in scene.entities if e.name != held and e.geometry.height > 0
                and e.top > bottom - 0.005]
        if not tall:
            self._palm = (None,)
            return None

        def gap(yaw: float) -> float:
            u = np.array([math.cos(yaw), math.sin(yaw)])
            w = np.array([-u[1], u[0]])
            out = math.inf
            for e in tall:
                d = np.asarray(e.position[:2], float) - c
                # distance from the circle's centre to the palm rectangle, less its radius
                dx = max(abs(float(d @ u)) - half_len, 0.0)
                dy = max(abs(float(d @ w)) - half_w, 0.0)
                out = min(out, math.hypot(dx, dy) - e.geometry.radius)
            return out

        yaws = [self.yaw + k * math.pi / 12 for k in (0, 1, -1, 2, -2, 3, -3, 4, -4, 5, -5, 6)]
        ok = [y for y in yaws if gap(y) >= self.PALM_GAP]
        best = ok[0] if ok else max(yaws, key=gap)
        self._palm = (best if ok or gap(best) > gap(self.yaw) else None,)
        return self._palm[0]

    #: the other jaw axis is taken when its fingers clear the neighbours by this much more, m
    JAW_PREFERENCE = 0.01

    def _jaw_turns(self, scene: Scene, obj: str, oyaw: float, period: float) -> int:
        """Quarter turns from the object's yaw to the tool yaw that picks it: the face-aligned
        yaw nearest the tool's, unless the open fingers would land on (or by) a neighbour
        there and the other axis clears them by ``JAW_PREFERENCE`` more."""
        near = round((self.yaw - oyaw) / period)
        c = np.asarray(scene.get(obj).position, float)
        reach = 0.5 * float(scene.platform.gripper_max_width) + 0.01  # open jaw + its pad

        def clearance(turns: int) -> float:
            a = oyaw + turns * period
            u = np.array([math.cos(a), math.sin(a)])
            tips = (c[:2] + reach * u, c[:2] - reach * u)
            gaps = [math.hypot(*(t - np.asarray(e.position[:2]))) - e.geometry.radius
                    for e in scene.entities if e.name != obj and e.geometry.height > 0
                    for t in tips]
            return min(gaps, default=math.inf)

        here, other = clearance(near), clearance(near + 1)
        if other > here + self.JAW_PREFERENCE and here < 0.02:
            # the other axis, turning the shorter way round to it
            return min((near + 1, near - 1), key=lambda k: abs(oyaw + k * period - self.yaw))
        return near

    def _gripper_width(self, scene: Scene, state: RobotState, subtask: PlanSubtask,
                       aligned: float = 0.0, step: int = 0) -> float:
        """The skill's discrete gripper action: close on the object to pick once within
        ``grasp_distance`` of it; open to release once every other goal channel holds and the
        subtask's ``not_before`` hold (``step`` is the local step) is over."""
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
                if step < self._release_from:
                    # the timing's completion event is the release: not before the window opens
                    least = -math.inf
                current = gripper_command(current, GripperState.OPEN,
                                          least - self.config.release_margin)
        self._gripper = 0.0 if current is GripperState.CLOSED else open_w
        return self._gripper


#: Clause kinds whose invariants (``G``) the MPC plans with a safety margin in the formula: the
#: user's constraints (the skills' guards get it on predicted samples, see guard_channels).
INVARIANT_KINDS = ("avoid", "safe_height", "speed_limit", "max_height")


def planar_target(m: Any, scene: Scene) -> np.ndarray | None:
    """Where a subtask's motion sends what it moves, in the table plane, on the live scene:
    the reference's pose plus the offset, or the absolute point; None when the reference is
    not in the scene."""
    if m.reference is None:
        return np.asarray(m.point[:2], float)
    if m.reference not in scene:
        return None
    ref = scene.get(m.reference).position
    return np.array([ref[0] + m.offset[0], ref[1] + m.offset[1]])


def _segment_gap(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> float:
    """Distance from point ``c`` to the segment ``a``-``b`` (all ``(2,)``)."""
    ab = b - a
    t = float(np.clip((c - a) @ ab / max(float(ab @ ab), 1e-12), 0.0, 1.0))
    return float(np.linalg.norm(a + t * ab - c))


def release_from(formula: Formula, subtask: PlanSubtask) -> int:
    """The first local step at which the subtask may let go of what it holds: after every
    ``not_before`` clause that keeps it held (``G[0,a-1](holding.<object> >= 0)``, on the
    subtask's clock in ``formula``), else 0."""
    parts = formula.args if len(subtask.clauses) > 1 and isinstance(formula, And) else (formula,)
    if len(parts) != len(subtask.clauses):
        return 0
    first = 0
    for part, clause in zip(parts, subtask.clauses):
        if clause.kind != "not_before" or not isinstance(part, Always):
            continue
        held = [n for n in part.signals() if subtask.channels[n].predicate == "holding"]
        if held:
            first = max(first, int(part.hi) + 1)
    return first


def arrive_early(formula: Formula, subtask: PlanSubtask, release: int) -> Formula:
    """The formula the MPC plans with when the subtask may not let go before local step
    ``release`` (a window opening at ``a > 0``): each goal ``F[a,b](goal)`` planned as
    ``F[0,b](goal)``, so that the arm brings the object to the target at once and holds it
    there, set down but not released, until the window opens (the release is the completion
    event: see docs/timing.md). Planning for ``F[a,b]`` directly leaves the arm idling far
    away until the window is inside the horizon, and then too little time to arrive. The
    monitor still checks the compiled formula."""
    if release <= 0:
        return formula
    parts = formula.args if len(subtask.clauses) > 1 and isinstance(formula, And) else (formula,)
    if len(parts) != len(subtask.clauses):
        return formula
    out = [Eventually(p.arg, 0, p.hi) if c.kind == "goal" and isinstance(p, Eventually)
           and p.lo > 0 else p for p, c in zip(parts, subtask.clauses)]
    return out[0] if len(out) == 1 else And(tuple(out))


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
