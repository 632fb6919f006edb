"""Whole-task monitors plugged into the loop, on the kinematic point robot (no simulator):
finished goals kept, objects not to disturb (and a shoved reference object is that violation
first), the settle phase, perception noise, and supervisors / switch rules as plug-ins."""

from __future__ import annotations

import numpy as np
import pytest

from stepstl.compiler import compile_plan
from stepstl.errors import RuntimeLoopError
from stepstl.runtime import (
    EpisodeStatus,
    EventKind,
    Reason,
    RunConfig,
    SubtaskStatus,
    SwitchRule,
    run,
)
from stepstl.runtime.invariants import Check, KeptGoals, ObjectMotion, Observation
from stepstl.skills import default_catalog
from stepstl.world import Pose, tabletop_scene

from .fakes import PointEnv, Straight

#: the red cube already 8 cm left of the pink mug, so a place of it completes at once
PLACED = (-0.05, 0.37, 0.02)
AWAY = (0.2, 0.3, 0.2)


def placed_scene():
    return tabletop_scene().with_poses({"red_cube": Pose(PLACED, 0.0)})


def place_then_away():
    spec = {"instruction": "x", "subtasks": [
        {"skill": "place", "description": "put the red cube 8 cm left of the pink mug",
         "params": {"object": "red_cube", "reference": "pink_mug", "offset": ["-8 cm", 0, 0]}},
        {"skill": "move_to", "params": {"point": list(AWAY)}, "description": "away"}]}
    return compile_plan(spec, default_catalog(), placed_scene())


class KnockEnv(PointEnv):
    """The red cube is knocked 5 cm aside at step ``at`` (the arm is far from it)."""

    def __init__(self, at: int = 40) -> None:
        super().__init__()
        self.scene = placed_scene()
        self.at = at

    def observe(self):
        if self.steps < self.at:
            return self.scene
        x, y, z = PLACED
        return self.scene.with_poses({"red_cube": Pose((x + 0.05, y, z), 0.0)})


def test_a_finished_goal_broken_later_recalls_with_the_kept_clause():
    plan = place_then_away()
    ep = run(plan, KnockEnv(), {"mpc": Straight(AWAY, speed=0.05)})
    assert ep.status is EpisodeStatus.FAILED
    fb = ep.feedback
    assert fb.reason is Reason.VIOLATION and fb.subtask == 1  # while "away" was active
    assert fb.label == "kept.0.0.goal" and fb.constraint.kind == "goal"
    assert "kept after it completed" in fb.constraint.words
    # at_offset's margin: the place's 1 cm tolerance minus the 5 cm it was knocked
    assert fb.margin == pytest.approx(0.01 - 0.05, abs=1e-6)
    # judged once the cube lay still again, not while it was "moving"
    assert ep.outcomes[0].status is SubtaskStatus.COMPLETED
    assert fb.step >= 40 + 24  # once a whole window (25 observations) after the knock
    violation = ep.events_of(EventKind.VIOLATION)[0]
    assert violation.data["invariant"] is True
    assert ep.history[-1].invariants["kept.0.0.goal"] == pytest.approx(fb.margin)
    # the arm was nowhere near: the displacement is not blamed on it (re-anchored instead)
    assert all(r.invariants.get("undisturbed.red_cube", 1.0) > 0 for r in ep.history)
    assert any("undisturbed.red_cube" in r.invariants for r in ep.history if r.step < 40)
    # without kept goals the same run succeeds: the active subtask alone never saw it
    ep = run(plan, KnockEnv(), {"mpc": Straight(AWAY, speed=0.05)},
             config=RunConfig(keep_goals=False))
    assert ep.succeeded


def test_a_later_subtask_that_moves_the_object_lifts_its_kept_goal():
    plan = place_then_away()
    env = PointEnv()
    env.scene = placed_scene()
    kept = KeptGoals(speed=0.02)
    motion = ObjectMotion(5, 0.02)
    for _ in range(5):
        motion.update(env.scene)
    obs = Observation(0, 0, plan.subtasks[0], env.scene, env.robot_state(), motion)
    kept.complete(plan.subtasks[0], obs)
    assert list(kept.kept) == ["kept.0.0.goal"]
    kept.start(plan, plan.subtasks[1], obs)  # "away" moves only the end effector
    assert list(kept.kept) == ["kept.0.0.goal"]
    assert [c.label for c in kept.check(obs)] == ["kept.0.0.goal"]
    kept.start(plan, plan.subtasks[0], obs)  # a place of the red cube again moves it
    assert kept.kept == {}


def test_end_effector_goals_are_not_kept():
    plan = place_then_away()
    kept = KeptGoals(speed=0.02)
    env = PointEnv()
    obs = Observation(0, 0, plan.subtasks[1], env.scene, env.robot_state(),
                      ObjectMotion(2, 0.02))
    kept.complete(plan.subtasks[1], obs)
    assert kept.kept == {}


class ShoveEnv(PointEnv):
    """The pink mug is pushed ahead of the gripper when the gripper runs into it low."""

    def __init__(self) -> None:
        super().__init__(start=(0.03, 0.22, 0.06))
        self.mug = np.array(tabletop_scene().get("pink_mug").position, float)

    def reset(self, *, seed=None, options=None):
        out = super().reset(seed=seed, options=options)
        self.mug = np.array(tabletop_scene().get("pink_mug").position, float)
        return out

    def step(self, action):
        out = super().step(action)
        gap = self.mug[1] - self.p[1]
        if abs(self.p[0] - self.mug[0]) < 0.04 and self.p[2] < 0.09 and gap < 0.07:
            self.mug[1] = self.p[1] + 0.07  # the gripper's body pushes the mug along +y
        return out

    def observe(self):
        return self.scene.with_poses({"pink_mug": Pose(tuple(self.mug), 0.0)})


class ShoveThenRise:
    """Drives into the mug at its height for 1 s, then rises 10 cm above where the mug is."""

    def start(self, subtask, formula, past):
        pass

    def act(self, scene, state, subtask, step):
        if step < 50:
            return np.array([0.0, 0.12, 0.0, 0.0, 0.084])
        mug = np.asarray(scene.get("pink_mug").position)
        target = mug + (0.0, 0.0, 0.10)
        d = target - np.asarray(state.ee_position)
        v = d / max(np.linalg.norm(d), 1e-9) * min(0.2, np.linalg.norm(d) / 0.02)
        return np.concatenate([v, [0.0, 0.084]])


def hover_over_the_mug():
    spec = {"instruction": "x", "subtasks": [
        {"skill": "move_to", "params": {"target": "pink_mug", "offset": [0, 0, "10 cm"]},
         "description": "move 10 cm above the pink mug"}]}
    return compile_plan(spec, default_catalog(), tabletop_scene())


def test_a_reference_the_robot_shoved_is_a_do_not_disturb_violation_first():
    plan = hover_over_the_mug()
    # without the invariant the goal silently follows the shoved mug: "success"
    ep = run(plan, ShoveEnv(), {"mpc": ShoveThenRise()}, config=RunConfig(undisturbed=False))
    assert ep.succeeded
    env = ShoveEnv()
    ep = run(plan, env, {"mpc": ShoveThenRise()})
    assert ep.status is EpisodeStatus.FAILED
    fb = ep.feedback
    assert fb.label == "undisturbed.pink_mug" and fb.constraint.kind == "undisturbed"
    assert fb.margin < 0 and fb.reason is Reason.VIOLATION
    assert "do not disturb the pink mug" in fb.text()
    assert ep.events_of(EventKind.COMPLETION) == ()
    # caught within a few steps of the mug passing 1 cm, long before the arm rose to it
    start = np.asarray(tabletop_scene().get("pink_mug").position)
    moved = [r for r in ep.history
             if np.linalg.norm(np.subtract(r.observation["pink_mug"][:3], start)) > 0.01]
    assert fb.step - moved[0].step <= 10 and fb.local_step < 50


class NoisyEnv(PointEnv):
    """Every entity's observed position jitters with ``sigma`` (m) of Gaussian noise per axis."""

    def __init__(self, sigma: float, seed: int = 0) -> None:
        super().__init__()
        self.sigma = sigma
        self.rng = np.random.default_rng(seed)

    def observe(self):
        return self.scene.with_poses({
            e.name: Pose(tuple(np.add(e.position, self.rng.normal(0, self.sigma, 3))), 0.0)
            for e in self.scene.entities})


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_perception_noise_of_a_few_mm_neither_trips_undisturbed_nor_blocks_settling(seed):
    plan = compile_plan({"instruction": "x", "subtasks": [
        {"skill": "move_to", "params": {"point": [0.1, 0.3, 0.2]}, "description": "a"}]},
        default_catalog(), tabletop_scene())
    ep = run(plan, NoisyEnv(0.003, seed), {"mpc": Straight((0.1, 0.3, 0.2))})
    assert ep.succeeded, ep.feedback and ep.feedback.text()
    worst = min(v for r in ep.history for k, v in r.invariants.items()
                if k.startswith("undisturbed."))
    assert worst > 0.004  # 3 mm of noise moved no smoothed pose by more than 6 mm
    assert ep.settle_steps < 25  # judged at rest within half a second


class DropEnv(PointEnv):
    """From step 50 the red cube slides (10 cm/s) for 0.4 s, then rests."""

    def __init__(self) -> None:
        super().__init__()
        self.scene = placed_scene()

    def observe(self):
        slid = 0.1 * 0.02 * min(max(self.steps - 50, 0), 20)
        x, y, z = PLACED
        return self.scene.with_poses({"red_cube": Pose((x, y + slid, z), 0.0)})


def test_the_task_is_done_only_once_the_world_is_at_rest():
    # place completes at once; "away" completes at step 61 while the cube still slides
    plan = place_then_away()
    ep = run(plan, DropEnv(), {"mpc": Straight(AWAY)}, config=RunConfig(keep_goals=False))
    assert ep.succeeded
    settled = ep.events_of(EventKind.SETTLED)
    done = ep.events_of(EventKind.COMPLETION)[-1]
    assert len(settled) == 1 and settled[0].step > 70 > done.step
    assert ep.settle_steps == settled[0].step - done.step
    hold = [r for r in ep.history if r.step > done.step]
    assert hold and all(r.executor == "hold" for r in hold)
    assert all(np.allclose(r.robot["ee_velocity"], 0) for r in hold[1:])
    # the goal is judged on the settled state: 4 cm of slide breaks the 1 cm tolerance
    ep = run(plan, DropEnv(), {"mpc": Straight(AWAY)})
    assert ep.status is EpisodeStatus.FAILED
    assert ep.feedback.label == "kept.0.0.goal"
    assert ep.feedback.margin == pytest.approx(0.01 - 0.04, abs=1e-6)


def test_a_world_that_never_settles_times_out_the_settle_phase():
    class Drift(PointEnv):
        def observe(self):
            bowl = self.scene.get("white_bowl")
            x, y, z = bowl.position
            return self.scene.with_poses({"white_bowl": Pose((x, y + 0.001 * self.steps, z), 0)})

    plan = compile_plan({"instruction": "x", "subtasks": [
        {"skill": "move_to", "params": {"point": [0.1, 0.3, 0.2]}, "description": "a"}]},
        default_catalog(), tabletop_scene())
    ep = run(plan, Drift(), {"mpc": Straight((0.1, 0.3, 0.2))},
             config=RunConfig(settle_timeout=0.5))
    assert ep.status is EpisodeStatus.FAILED
    fb = ep.feedback
    assert fb.reason is Reason.TIMEOUT and fb.label == "settle"
    assert ep.settle_steps == 25
    assert "white_bowl still moving" in ep.events_of(EventKind.TIMEOUT)[0].detail


class PathBudget:
    """A cost-based monitor (the evaluation baseline): the end effector's path length so far
    must stay under a budget."""

    def __init__(self, budget: float) -> None:
        self.budget = budget
        self.length = 0.0
        self.last = None
        self.starts = []

    def start(self, plan, subtask, obs, *, replanned=False):
        self.starts.append((subtask.index, obs.step, replanned))

    def complete(self, subtask, obs):
        pass

    def check(self, obs):
        from stepstl.compiler.plan import Clause
        from stepstl.stl import parse

        p = np.asarray(obs.state.ee_position, float)
        if self.last is not None:
            self.length += float(np.linalg.norm(p - self.last))
        self.last = p
        clause = Clause("cost", parse("G(path_budget >= 0)"), "task", "$", "path budget", "task")
        return [Check("cost.path", self.budget - self.length, clause)]


def test_a_cost_based_supervisor_plugs_in_without_touching_the_loop():
    plan = compile_plan({"instruction": "x", "subtasks": [
        {"skill": "move_to", "params": {"point": [0.1, 0.3, 0.2]}, "description": "a"}]},
        default_catalog(), tabletop_scene())
    budget = PathBudget(0.05)
    ep = run(plan, PointEnv(), {"mpc": Straight((0.1, 0.3, 0.2))}, supervisors=[budget])
    assert ep.status is EpisodeStatus.FAILED
    assert ep.feedback.label == "cost.path" and ep.feedback.margin < 0
    assert budget.starts == [(0, 0, False)]
    assert set(ep.history[-1].invariants) == {"cost.path"}  # [] + ours: no default monitors
    # 0.2 m/s for 0.02 s is 4 mm a step: the 13th step passes 5 cm
    assert ep.feedback.step == 13


def test_switch_rules_can_be_derived_from_the_plan():
    from .test_loop import TARGET, plan_of, reach_avoid_spec

    plan = plan_of(reach_avoid_spec())
    from stepstl.runtime import MpcExecutor

    def rule(sub):
        if "avoid.stove" in sub.channels:
            return SwitchRule(primary="policy", fallback="mpc", trigger="avoid.stove",
                              below=0.06)
        return None

    ep = run(plan, PointEnv(), {"policy": Straight(TARGET), "mpc": MpcExecutor()},
             switches=rule)
    assert ep.succeeded, ep.feedback and ep.feedback.text()
    assert ep.outcomes[0].executors == ("policy", "mpc")


def test_new_settings_are_checked():
    with pytest.raises(RuntimeLoopError, match="settle_speed must be a finite number of m/s"):
        RunConfig(settle_speed=0)
    with pytest.raises(RuntimeLoopError, match="disturb_threshold"):
        RunConfig(disturb_threshold=float("nan"))
    with pytest.raises(RuntimeLoopError, match="keep_goals must be True or False"):
        RunConfig(keep_goals=1)
    assert RunConfig(settle_timeout=0).settle_timeout == 0


def test_settle_timeout_zero_judges_the_goals_at_the_completing_step():
    plan = place_then_away()
    ep = run(plan, DropEnv(), {"mpc": Straight(AWAY)},
             config=RunConfig(settle_timeout=0, keep_goals=False))
    assert ep.succeeded and ep.settle_steps == 0
    assert ep.steps == ep.events_of(EventKind.COMPLETION)[-1].step


def test_a_released_object_is_at_rest_only_a_whole_window_after_the_release():
    # regression (stack3): a carried cube's lift and last descent averaged to a slope near
    # zero, so the cube counted as at rest mid-drop and was anchored 1 cm above where it landed
    scene = tabletop_scene()
    motion = ObjectMotion(10, 0.02)
    z = [0.02 + 0.004 * k for k in range(5)] + [0.036 - 0.004 * k for k in range(5)]
    for zk in z:  # carried: up 1.6 cm and back down
        motion.update(scene.with_poses({"red_cube": Pose((-0.15, 0.24, zk), 0.0)}), "red_cube")
    assert motion.speed("red_cube") < 0.02  # what fooled the slope
    rest = scene.with_poses({"red_cube": Pose((-0.15, 0.24, 0.02), 0.0)})
    for k in range(10):
        motion.update(rest, None)  # let go: a fresh window
        assert motion.at_rest("red_cube", 0.02) is (k == 9)
    assert motion.position("red_cube")[2] == pytest.approx(0.02)
