"""Scripted expert demonstrations of picking a cube, recorded as a LeRobot-style data set.

:func:`record_pick_demos` resets a scenario once per episode (layout seeds ``seed, seed+1, ...``),
lets :class:`~stepstl.sim.scripted.ScriptedSkills` pick the cube in velocity control and records,
at the control rate, the front and wrist images, the proprioceptive state and the commanded
action (:mod:`stepstl.policy.dataset`). Failed demonstrations are dropped and counted.

``noise`` injects Gaussian velocity noise into the *executed* command while the *recorded*
action stays the expert's (DART, Laskey et al. 2017): the expert corrects from states slightly
off its own path, which is what a cloned policy meets when it drifts.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from stepstl.errors import SimError
from stepstl.policy.dataset import DatasetInfo, Episode, write_dataset
from stepstl.sim.scenario import ScenarioConfig, load_scenario


def without(scenario: ScenarioConfig, kind: str = "obstacle") -> ScenarioConfig:
    """``scenario`` without its objects of ``kind`` (``--no-obstacle``). The other objects keep
    their poses for a layout seed: the obstacle is drawn after them."""
    return dataclasses.replace(scenario, objects=tuple(o for o in scenario.objects
                                                       if o.kind != kind))


def sensor_state(obs: dict[str, np.ndarray]) -> np.ndarray:
    """The policy's proprioceptive state from an observation: (5,) float32
    ``[ee_x, ee_y, ee_z, ee_yaw, gripper_width]``."""
    return np.concatenate([obs["ee_pos"], obs["ee_yaw"], obs["gripper_width"]]).astype(np.float32)


class _Noisy:
    """Env proxy for the expert: steps with noisy velocities, reports the clean action."""

    MOVING = 0.05  #: m/s: commands slower than this (the last millimetre) get no noise

    def __init__(self, env: Any, sigma: float, rng: np.random.Generator) -> None:
        self._env, self._sigma, self._rng = env, sigma, rng

    def step(self, action):
        a = np.asarray(action, float).copy()
        # only while travelling: the expert's waypoint test wants the reference exactly on
        # target, which a correction smaller than 1 mm per step reaches undisturbed
        if self._sigma > 0 and float(np.linalg.norm(a[:3])) > self.MOVING:
            a[:3] += self._rng.normal(0.0, self._sigma, 3)
        return self._env.step(a)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._env, name)


class _Recording:
    """One episode being recorded: the state and images before each action, and the action."""

    def __init__(self, env: Any, cameras: tuple[str, ...], size: tuple[int, int],
                 lo: np.ndarray, hi: np.ndarray) -> None:
        self.env, self.cameras, self.lo, self.hi = env, cameras, lo, hi
        self.renderer = env.renderer(size)
        self.states: list[np.ndarray] = []
        self.actions: list[np.ndarray] = []
        self.frames: dict[str, list[np.ndarray]] = {c: [] for c in cameras}

    def snap(self, obs: dict[str, np.ndarray]) -> None:
        self.states.append(sensor_state(obs))
        for c in self.cameras:
            self.frames[c].append(self.renderer.rgb(self.env.data, c))

    def on_step(self, obs: dict[str, np.ndarray], action: np.ndarray) -> None:
        self.actions.append(np.clip(np.asarray(action, float), self.lo, self.hi)
                            .astype(np.float32))
        self.snap(obs)

    def episode(self, seed: int) -> Episode:
        t = len(self.actions)  # the last observation has no action
        return Episode({c: np.stack(self.frames[c][:t]) for c in self.cameras},
                       np.stack(self.states[:t]), np.stack(self.actions), seed)


@dataclass(frozen=True)
class RecordResult:
    """What :func:`record_pick_demos` did: the data set, and which seeds failed and why."""

    info: DatasetInfo
    kept: tuple[int, ...]
    dropped: tuple[tuple[int, str], ...]


def record_pick_demos(out: str | Path, *, scenario: str | ScenarioConfig = "chest_obstacle",
                      no_obstacle: bool = True, episodes: int = 30, seed: int = 0,
                      size: tuple[int, int] = (96, 96), cameras: tuple[str, ...] = ("front", "wrist"),
                      noise: float = 0.03, hold_s: float = 0.3, overwrite: bool = False,
                      progress: Callable[[int, bool], None] | None = None) -> RecordResult:
    """Record ``episodes`` scripted picks of the scenario's cube into a data set at ``out``.

    Args:
        out: data set folder (new or empty unless ``overwrite``).
        scenario: scenario name, path or config; its first cube is picked.
        no_obstacle: drop the scenario's obstacles.
        episodes, seed: layout seeds ``seed .. seed + episodes - 1``.
        size: image ``(width, height)``.
        cameras: cameras recorded.
        noise: std of the velocity noise added to the executed command, m/s.
        hold_s: seconds of holding still (cube lifted) appended to each demo.
        progress: called after each episode with ``(episodes done, kept)``.

    Raises:
        SimError: the scenario has no cube, or bad arguments.
        DatasetError / OutputExistsError: see :func:`~stepstl.policy.dataset.write_dataset`.
    """
    from stepstl.sim.env import make_env
    from stepstl.sim.scripted import ScriptedSkills

    if episodes < 1 or noise < 0 or hold_s < 0:
        raise SimError(f"episodes must be >= 1 and noise, hold_s >= 0; got episodes={episodes}, "
                       f"noise={noise}, hold_s={hold_s}")
    sc = scenario if isinstance(scenario, ScenarioConfig) else load_scenario(scenario)
    if no_obstacle:
        sc = without(sc)
    cubes = [o.name for o in sc.objects if o.kind == "cube"]
    if not cubes:
        raise SimError(f"scenario {sc.name!r} has no cube to pick; choose one with a cube "
                       "(chest_obstacle)")
    cube = cubes[0]
    support = sc.spec(cube).rests_on or "table"
    env = make_env(sc, control="velocity")
    lo, hi = env.action_space.low.astype(float), env.action_space.high.astype(float)
    kept: list[Episode] = []
    kept_seeds: list[int] = []
    dropped: list[tuple[int, str]] = []
    try:
        for i in range(episodes):
            s = seed + i
            obs, _ = env.reset(seed=s)
            rec = _Recording(env, cameras, size, lo, hi)
            rec.snap(obs)
            rng = np.random.default_rng([s, 7])
            skills = ScriptedSkills(_Noisy(env, noise, rng), on_step=rec.on_step)
            z0 = env.object_pose(cube)[0][2]
            result = skills.pick(cube)
            if result.ok and hold_s > 0:
                skills.env = env  # hold still without noise
                skills.wait(hold_s)
            lifted = env.object_pose(cube)[0][2] - z0
            grasped = bool(env.contacts()[1][env.index.object_names.index(cube)])
            ok = result.ok and grasped and lifted > 0.06
            if ok:
                kept.append(rec.episode(s))
                kept_seeds.append(s)
            else:
                dropped.append((s, f"{result.outcome.value}: {result.detail}".strip(": ")
                                or "not lifted"))
            if progress is not None:
                progress(i + 1, ok)
    finally:
        env.close()
    recording = {"scenario": sc.name, "no_obstacle": no_obstacle, "object": cube,
                 "first_seed": seed, "episodes_asked": episodes, "kept_seeds": kept_seeds,
                 "dropped": [{"seed": s, "why": w} for s, w in dropped], "noise": noise,
                 "control": "velocity", "dt": env.config.dt, "hold_s": hold_s,
                 "expert": "stepstl.sim.scripted.ScriptedSkills.pick"}
    info = write_dataset(out, kept, fps=1.0 / env.config.dt,
                         task=f"pick the {cube.replace('_', ' ')} out of the {support}",
                         recording=recording, overwrite=overwrite)
    return RecordResult(info, tuple(kept_seeds), tuple(dropped))
