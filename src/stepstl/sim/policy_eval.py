"""The simulator side of learned policies: camera sensors, ground-truth pick checks, and the
policy-alone evaluation (``stepstl policy eval``)."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from stepstl.sim import objects as obj
from stepstl.sim.demos import sensor_state, without
from stepstl.sim.scenario import ScenarioConfig, load_scenario


class SimSensors:
    """What a :class:`~stepstl.policy.executor.PolicyExecutor` reads from the live environment:
    the cameras it was trained on, rendered now, and the proprioceptive state.

    Args:
        env: a :class:`~stepstl.sim.env.TabletopEnv`.
    """

    def __init__(self, env: Any) -> None:
        self.env = env

    def images(self, cameras: tuple[str, ...], size: tuple[int, int]) -> dict[str, np.ndarray]:
        """``{camera: uint8 (H, W, 3)}`` rendered from the current state."""
        r = self.env.renderer(size)
        return {c: r.rgb(self.env.data, c) for c in cameras}

    def state(self) -> np.ndarray:
        """(5,) ``[ee_x, ee_y, ee_z, ee_yaw, gripper_width]``."""
        tcp, yaw = self.env.tcp_pose()
        return sensor_state({"ee_pos": tcp, "ee_yaw": np.array([yaw]),
                             "gripper_width": np.array([self.env.gripper_width()])})


class PickJudge:
    """Ground truth of a pick out of a support: the cube held with its bottom above the
    support's top (a chest's walls) by ``clearance``; and robot contacts with obstacles.

    Args:
        env: the environment, reset.
        cube: the object picked; its ``rests_on`` is the support.
        clearance: m above the support's top.
    """

    def __init__(self, env: Any, cube: str, clearance: float = 0.01) -> None:
        self.env, self.cube = env, cube
        sc = env.scenario
        spec = sc.spec(cube)
        self._hh = obj.half_height(spec.kind, spec.size)
        self.support = spec.rests_on
        names = env.index.object_names
        self._i = names.index(cube)
        self.obstacles = tuple(o.name for o in sc.objects if o.kind == "obstacle")
        self._obs_i = [names.index(n) for n in self.obstacles]
        if self.support is not None:
            s = sc.spec(self.support)
            top = env.object_pose(self.support)[0][2] + obj.half_height(s.kind, s.size)
        else:
            top = 0.0
        self.lift_z = float(top + clearance)
        self.contact_steps = 0
        self.first_contact: int | None = None

    def lifted_out(self) -> bool:
        """The cube is grasped and its bottom is above the support's top + clearance."""
        _, grasped = self.env.contacts()
        z = self.env.object_pose(self.cube)[0][2] - self._hh
        return bool(grasped[self._i]) and z > self.lift_z

    def update(self, step: int) -> bool:
        """Count a robot-obstacle contact at ``step``; returns whether there is one now."""
        robot, _ = self.env.contacts()
        hit = bool(any(robot[i] for i in self._obs_i))
        if hit:
            self.contact_steps += 1
            if self.first_contact is None:
                self.first_contact = step
        return hit


@dataclass(frozen=True)
class PolicyTrial:
    """One policy-alone trial."""

    seed: int
    success: bool
    steps: int
    collided: bool
    detail: str
    ms_per_step: float
    path: tuple[tuple[float, float, float], ...] = ()

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d.pop("path")
        return d


def run_policy(env: Any, policy: Any, judge: PickJudge, max_steps: int,
               on_step: Callable[[int, np.ndarray], None] | None = None) -> PolicyTrial:
    """Run ``policy`` alone from the environment's current state until the cube is lifted out
    or ``max_steps`` pass."""
    sensors = SimSensors(env)
    times = []
    path = []
    for k in range(max_steps):
        t0 = time.perf_counter()
        a = policy.act(sensors.images(policy.cameras, policy.image_size), sensors.state())
        times.append(time.perf_counter() - t0)
        env.step(a)
        path.append(tuple(float(v) for v in env.tcp_pose()[0]))
        judge.update(k)
        if on_step is not None:
            on_step(k, a)
        if judge.lifted_out():
            return PolicyTrial(env.layout_seed, True, k + 1, judge.first_contact is not None,
                               "", 1000 * float(np.median(times)), tuple(path))
    cube = env.object_pose(judge.cube)[0]
    return PolicyTrial(env.layout_seed, False, max_steps, judge.first_contact is not None,
                       f"not lifted out after {max_steps} steps: cube at "
                       f"{np.round(cube, 3).tolist()}, tcp at "
                       f"{np.round(env.tcp_pose()[0], 3).tolist()}",
                       1000 * float(np.median(times)), tuple(path))


def evaluate_policy(policy: Any, *, scenario: str | ScenarioConfig = "chest_obstacle",
                    no_obstacle: bool = True, trials: int = 30, seed: int = 1000,
                    max_steps: int = 500, threads: int = 1,
                    progress: Callable[[PolicyTrial], None] | None = None) -> list[PolicyTrial]:
    """The policy alone on layout seeds ``seed .. seed + trials - 1``; ground-truth success."""
    from stepstl.policy.train import set_threads
    from stepstl.sim.env import make_env

    set_threads(threads)
    sc = scenario if isinstance(scenario, ScenarioConfig) else load_scenario(scenario)
    if no_obstacle:
        sc = without(sc)
    cube = next(o.name for o in sc.objects if o.kind == "cube")
    env = make_env(sc, control="velocity")
    out = []
    try:
        for s in range(seed, seed + trials):
            env.reset(seed=s)
            r = run_policy(env, policy, PickJudge(env, cube), max_steps)
            out.append(r)
            if progress is not None:
                progress(r)
    finally:
        env.close()
    return out
