"""Scripted pick, place and stack routines on top of the Cartesian controller.

They serve as demonstrators for learned policies and as a sanity check of the simulation:
a well-chosen transit height stacks three cubes; a transit height below the top of the stack
drags the carried cube through it and knocks it over (real contact physics).
"""

from __future__ import annotations

import enum
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from stepstl.errors import SimError
from stepstl.sim import objects as obj
from stepstl.sim.env import GRIPPER_OPEN, TabletopEnv

log = logging.getLogger(__name__)

StepHook = Callable[[dict, np.ndarray], None]


class Outcome(str, enum.Enum):
    """How a scripted routine ended."""

    SUCCESS = "success"
    MISSED_GRASP = "missed_grasp"
    DROPPED = "dropped"
    TIMEOUT = "timeout"
    KNOCKED_OVER = "knocked_over"
    MISPLACED = "misplaced"


@dataclass(frozen=True)
class SkillConfig:
    """Parameters of the scripted routines.

    Attributes:
        transit_height: tcp height for moves between pick and place (m above the table).
            Too low and a carried cube sweeps through whatever stands in the way.
        hover_height: height above an object's top where the descent starts (m).
        descent_speed: speed limit for the final descent and the lift-off (m/s).
        grasp_offset: tcp height relative to the object centre at grasp time (m); the
            fingertips reach 22 mm below the tcp, so 4 mm keeps them 2 mm above the surface
            a 4 cm cube stands on (the table, a chest's floor).
        pregrasp_margin: jaw opening beyond the object's width during the descent (m);
            a narrow opening fits between a chest's walls.
        place_clearance: gap left under a released object (m).
        pos_tol: position tolerance for a waypoint (m).
        grip_time: seconds the jaws are given to close or open.
        max_move_time: seconds a single move may take before a timeout.
    """

    transit_height: float = 0.16
    hover_height: float = 0.05
    descent_speed: float = 0.12
    grasp_offset: float = 0.004
    pregrasp_margin: float = 0.025
    place_clearance: float = 0.004
    pos_tol: float = 0.003
    grip_time: float = 0.4
    max_move_time: float = 6.0


@dataclass(frozen=True)
class SkillResult:
    """Result of a scripted routine.

    Attributes:
        outcome: how it ended.
        steps: control steps taken.
        detail: one line for people.
    """

    outcome: Outcome
    steps: int
    detail: str = ""

    @property
    def ok(self) -> bool:
        """True on :attr:`Outcome.SUCCESS`."""
        return self.outcome is Outcome.SUCCESS


class ScriptedSkills:
    """Pick, place and stack by waypoints on a :class:`TabletopEnv` in either control mode.

    Args:
        env: a reset environment.
        config: routine parameters.
        on_step: called after every ``env.step`` with ``(observation, action)``; the demo
            recorder hooks in here.
    """

    def __init__(self, env: TabletopEnv, config: SkillConfig | None = None,
                 on_step: StepHook | None = None) -> None:
        self.env = env
        self.config = config or SkillConfig()
        self.on_step = on_step
        self.steps = 0
        self._grip = GRIPPER_OPEN

    # ------------------------------------------------------------------ primitives
    def _act(self, pos: np.ndarray, yaw: float, speed: float | None) -> dict:
        env = self.env
        ctrl = env.controller
        cc = ctrl.config
        if env.config.control == "position":
            target = np.asarray(pos, float)
            if speed is not None:  # slow moves: feed an intermediate target
                delta = target - ctrl.ref_pos
                dist = float(np.linalg.norm(delta))
                step = speed * env.config.dt
                if dist > step:
                    target = ctrl.ref_pos + delta * (step / dist)
            action = np.array([*target, yaw, self._grip])
        else:
            v = (np.asarray(pos, float) - ctrl.ref_pos) / env.config.dt
            limit = min(speed or cc.max_speed, cc.max_speed)
            n = float(np.linalg.norm(v))
            if n > limit:
                v *= limit / n
            dyaw = (yaw - ctrl.ref_yaw + math.pi) % (2 * math.pi) - math.pi
            action = np.array([*v, dyaw / env.config.dt, self._grip])
        obs, *_ = env.step(action)
        self.steps += 1
        if self.on_step is not None:
            self.on_step(obs, action)
        return obs

    def move_to(self, pos, yaw: float, speed: float | None = None) -> bool:
        """Drive the tcp to ``pos`` (3,) and ``yaw``; False on timeout."""
        cfg, env = self.config, self.env
        pos = np.asarray(pos, float)
        for _ in range(int(cfg.max_move_time / env.config.dt)):
            self._act(pos, yaw, speed)
            tcp, tyaw = env.tcp_pose()
            dyaw = abs((tyaw - yaw + math.pi) % (2 * math.pi) - math.pi)
            if np.linalg.norm(tcp - pos) < cfg.pos_tol and dyaw < 0.03 \
                    and np.linalg.norm(env.controller.ref_pos - pos) < 1e-6:
                return True
        log.debug("move_to %s timed out at %s", pos, env.tcp_pose()[0])
        return False

    def grip(self, width: float) -> None:
        """Command the jaws and hold the current pose for ``grip_time``."""
        self._grip = float(width)
        ctrl = self.env.controller
        pos, yaw = ctrl.ref_pos.copy(), ctrl.ref_yaw
        for _ in range(int(self.config.grip_time / self.env.config.dt)):
            self._act(pos, yaw, None)

    def wait(self, seconds: float) -> None:
        """Hold the current pose."""
        ctrl = self.env.controller
        pos, yaw = ctrl.ref_pos.copy(), ctrl.ref_yaw
        for _ in range(round(seconds / self.env.config.dt)):
            self._act(pos, yaw, None)

    def _grasp_yaw(self, name: str) -> float:
        """Object yaw (mod 90 deg for boxes) closest to the current tcp yaw."""
        _, oyaw = self.env.object_pose(name)
        cur = self.env.controller.ref_yaw
        period = math.pi / 2
        k = round((cur - oyaw) / period)
        return oyaw + k * period

    # ------------------------------------------------------------------ routines
    def pick(self, name: str) -> SkillResult:
        """Grasp object ``name`` from above and lift it to the transit height."""
        env, cfg = self.env, self.config
        start = self.steps
        spec = env.scenario.spec(name)
        if spec.kind != "cube":
            raise SimError(f"the scripted pick grasps cubes only, {name!r} is a {spec.kind!r}; "
                           f"pick one of the cubes")
        pos, _ = env.object_pose(name)
        yaw = self._grasp_yaw(name)
        top = pos[2] + obj.half_height(spec.kind, spec.size)
        self._grip = min(GRIPPER_OPEN, 2 * spec.size[0] + cfg.pregrasp_margin)
        approach_z = max(cfg.transit_height, top + cfg.hover_height)
        # Level off at the approach height first, then travel horizontally: the height of the
        # whole approach is then the transit height (what an obstacle on the path meets).
        tcp, _ = env.tcp_pose()
        if abs(tcp[2] - approach_z) > cfg.pos_tol and \
                not self.move_to([tcp[0], tcp[1], approach_z], env.controller.ref_yaw):
            return SkillResult(Outcome.TIMEOUT, self.steps - start, "approach timed out")
        if not self.move_to([pos[0], pos[1], approach_z], yaw):
            return SkillResult(Outcome.TIMEOUT, self.steps - start, "approach timed out")
        pos, _ = env.object_pose(name)  # re-localize before the descent
        yaw = self._grasp_yaw(name)
        self.move_to([pos[0], pos[1], top + cfg.hover_height], yaw)
        ok = self.move_to([pos[0], pos[1], pos[2] + cfg.grasp_offset], yaw, cfg.descent_speed)
        if not ok:
            return SkillResult(Outcome.TIMEOUT, self.steps - start, "descent timed out")
        self.grip(0.0)
        tcp, _ = env.tcp_pose()
        self.move_to([tcp[0], tcp[1], cfg.transit_height], yaw, cfg.descent_speed)
        lifted, _ = env.object_pose(name)
        _, grasped = env.contacts()
        i = env.index.object_names.index(name)
        if not grasped[i] or lifted[2] < pos[2] + 0.5 * (cfg.transit_height - pos[2]):
            return SkillResult(Outcome.MISSED_GRASP, self.steps - start,
                               f"{name} at z={lifted[2]:.3f} after the lift")
        return SkillResult(Outcome.SUCCESS, self.steps - start)

    def place(self, name: str, xy, support_z: float, yaw: float | None = None) -> SkillResult:
        """Carry the held object ``name`` over ``xy`` and release it on a surface at ``support_z``.

        Args:
            name: the held object.
            xy: target centre ``(x, y)`` in the table plane (m).
            support_z: height of the surface it should rest on (m).
            yaw: object yaw at release (rad); ``None`` keeps the current tcp yaw.
        """
        env, cfg = self.env, self.config
        start = self.steps
        spec = env.scenario.spec(name)
        hh = obj.half_height(spec.kind, spec.size)
        opos, _ = env.object_pose(name)
        tcp, tyaw = env.tcp_pose()
        offset = opos - tcp  # where the object hangs relative to the tcp
        yaw = tyaw if yaw is None else yaw
        release_z = support_z + hh + cfg.place_clearance - offset[2]
        x, y = float(xy[0]) - offset[0], float(xy[1]) - offset[1]
        if not self.move_to([x, y, cfg.transit_height], yaw):
            return SkillResult(Outcome.TIMEOUT, self.steps - start, "transit timed out")
        _, grasped = env.contacts()
        if not grasped[env.index.object_names.index(name)]:
            return SkillResult(Outcome.DROPPED, self.steps - start, f"{name} lost in transit")
        self.move_to([x, y, max(release_z + cfg.hover_height, min(cfg.transit_height,
                                                                    release_z + 0.08))], yaw)
        if not self.move_to([x, y, release_z], yaw, cfg.descent_speed):
            return SkillResult(Outcome.TIMEOUT, self.steps - start, "descent timed out")
        self.grip(GRIPPER_OPEN)
        tcp, _ = env.tcp_pose()
        self.move_to([tcp[0], tcp[1], max(cfg.transit_height, tcp[2] + 0.05)], yaw,
                     cfg.descent_speed)
        return SkillResult(Outcome.SUCCESS, self.steps - start)

    def pick_and_place(self, name: str, xy, support_z: float = 0.0) -> SkillResult:
        """Pick ``name`` and put it down at ``xy`` on a surface at ``support_z``.

        Success: the object rests within 1.5 cm of ``xy`` at the right height.
        """
        start = self.steps
        r = self.pick(name)
        if not r.ok:
            return SkillResult(r.outcome, self.steps - start, r.detail)
        r = self.place(name, xy, support_z)
        if not r.ok:
            return SkillResult(r.outcome, self.steps - start, r.detail)
        self.wait(0.3)
        pos, _ = self.env.object_pose(name)
        spec = self.env.scenario.spec(name)
        err = float(np.hypot(pos[0] - xy[0], pos[1] - xy[1]))
        dz = abs(pos[2] - (support_z + obj.half_height(spec.kind, spec.size)))
        if err > 0.015 or dz > 0.01:
            return SkillResult(Outcome.MISPLACED, self.steps - start,
                               f"{name} ended {err * 100:.1f} cm from the target, "
                               f"dz {dz * 100:.1f} cm")
        return SkillResult(Outcome.SUCCESS, self.steps - start)

    def put_on(self, name: str, target: str) -> SkillResult:
        """Pick cube ``name`` and put it on (or into) object ``target``'s support surface.

        The surface is a plate's or cube's top, or a bowl's, tray's or chest's floor; the
        target's live pose is read just before the pick.
        """
        spec = self.env.scenario.spec(target)
        pos, _ = self.env.object_pose(target)
        return self.pick_and_place(name, pos[:2],
                                   float(pos[2]) + obj.support_offset(spec.kind, spec.size))

    def stack(self, names: list[str] | tuple[str, ...]) -> SkillResult:
        """Stack ``names[1:]`` in order onto ``names[0]`` (cubes), re-observing the stack each time.

        Cubes that already stand in order at the bottom of ``names`` (a stack built earlier)
        are left where they are and the routine continues from the first one missing.

        Success: every cube rests on the one below within 1.2 cm in the table plane and 1 cm in
        height, measured 0.5 s after the last release.
        """
        env = self.env
        start = self.steps
        if len(names) < 2:
            raise SimError(f"stack needs at least two cubes, got {list(names)}")
        first = 1
        while first < len(names) and stack_intact(env, names[: first + 1]):
            first += 1
        for i in range(first, len(names)):
            below = names[i - 1]
            r = self.pick(names[i])
            if not r.ok:
                return SkillResult(r.outcome, self.steps - start, f"pick {names[i]}: {r.detail}")
            if not self._stack_intact(names[:i]):
                return SkillResult(Outcome.KNOCKED_OVER, self.steps - start,
                                   f"the stack fell while picking {names[i]}")
            bpos, byaw = env.object_pose(below)
            bspec = env.scenario.spec(below)
            top = bpos[2] + obj.half_height(bspec.kind, bspec.size)
            before = np.array([env.object_pose(n)[0] for n in names[:i]])
            r = self.place(names[i], bpos[:2], top, yaw=self._aligned_yaw(byaw))
            after = np.array([env.object_pose(n)[0] for n in names[:i]])
            moved = float(np.max(np.linalg.norm(after - before, axis=1)))
            if not self._stack_intact(names[:i]) or moved > 0.01:
                return SkillResult(Outcome.KNOCKED_OVER, self.steps - start,
                                   f"the stack was knocked (moved {moved * 100:.1f} cm) while "
                                   f"placing {names[i]}")
            if not r.ok:
                return SkillResult(r.outcome, self.steps - start, f"place {names[i]}: {r.detail}")
        self.wait(0.5)
        if not self._stack_intact(names):
            return SkillResult(Outcome.KNOCKED_OVER, self.steps - start,
                               "the stack is not standing")
        return SkillResult(Outcome.SUCCESS, self.steps - start)

    def _aligned_yaw(self, below_yaw: float) -> float:
        cur = self.env.controller.ref_yaw
        k = round((cur - below_yaw) / (math.pi / 2))
        return below_yaw + k * math.pi / 2

    def _stack_intact(self, names) -> bool:
        return stack_intact(self.env, names)


def stack_intact(env: TabletopEnv, names, xy_tol: float = 0.012, z_tol: float = 0.01) -> bool:
    """True when ``names`` (bottom first) stand on each other on the table.

    Each cube must be within ``xy_tol`` of the one below in the table plane and at the height
    of a resting stack within ``z_tol``.
    """
    z = 0.0
    prev = None
    for n in names:
        spec = env.scenario.spec(n)
        hh = obj.half_height(spec.kind, spec.size)
        pos, _ = env.object_pose(n)
        if abs(pos[2] - (z + hh)) > z_tol:
            return False
        if prev is not None and np.hypot(*(pos[:2] - prev[:2])) > xy_tol:
            return False
        z += 2 * hh
        prev = pos
    return True


def _stack_task(skills: ScriptedSkills) -> SkillResult:
    return skills.stack(("red_cube", "green_cube", "blue_cube"))


def _pick_place_task(skills: ScriptedSkills) -> SkillResult:
    return skills.put_on("red_cube", "plate")


#: Scripted demonstration tasks: ``{task: (default scenario, routine)}``.
DEMO_TASKS: dict[str, tuple[str, Callable[[ScriptedSkills], SkillResult]]] = {
    "stack": ("stack3", _stack_task),
    "pick_place": ("pick_place", _pick_place_task),
}


def run_task(task: str, env: TabletopEnv, config: SkillConfig | None = None,
             on_step: StepHook | None = None) -> SkillResult:
    """Run a scripted task of :data:`DEMO_TASKS` on a reset environment.

    Raises:
        SimError: unknown task name (lists the valid ones).
    """
    if task not in DEMO_TASKS:
        from stepstl.errors import one_of

        raise SimError(f"unknown scripted task {task!r}; expected one of {one_of(DEMO_TASKS)}")
    return DEMO_TASKS[task][1](ScriptedSkills(env, config, on_step))
