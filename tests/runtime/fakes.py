"""Small stand-ins for the runtime tests: a kinematic point-robot environment over the fixed
tabletop scene, and scripted executors."""

from __future__ import annotations

import time

import numpy as np

from stepstl.world import RobotState, tabletop_scene

HOME = (0.0, 0.17, 0.28)


class PointEnv:
    """The end effector integrates the commanded velocity exactly (p += dt v, |v| clipped to
    0.3 m/s per axis); entities stay where ``tabletop_scene()`` puts them."""

    def __init__(self, start=HOME, dt: float = 0.02) -> None:
        self.scene = tabletop_scene()
        self.start = np.asarray(start, float)
        self.dt = dt
        self.p = self.start.copy()
        self.v = np.zeros(3)
        self.width = 0.084
        self.steps = 0

    def reset(self, *, seed=None, options=None):
        self.p = self.start.copy()
        self.v = np.zeros(3)
        self.steps = 0
        return {}, {}

    def step(self, action):
        a = np.asarray(action, float)
        self.v = np.clip(a[:3], -0.3, 0.3)
        self.p = self.p + self.dt * self.v
        self.width = float(a[4])
        self.steps += 1
        return {}, 0.0, False, False, {}

    def observe(self):
        return self.scene

    def robot_state(self):
        return RobotState(self.p.copy(), self.v.copy(), np.array(self.width))


class Straight:
    """Heads straight for a point at ``speed`` m/s, whatever the formula says."""

    def __init__(self, target, speed: float = 0.2, sleep: float = 0.0) -> None:
        self.target = np.asarray(target, float)
        self.speed = speed
        self.sleep = sleep
        self.starts = []

    def start(self, subtask, formula, past):
        self.starts.append((subtask.index, {k: len(v) for k, v in past.items()}))

    def act(self, scene, state, subtask, step):
        if self.sleep:
            time.sleep(self.sleep)
        d = self.target - np.asarray(state.ee_position, float)
        n = float(np.linalg.norm(d))
        v = d / n * min(self.speed, n / 0.02) if n > 1e-9 else np.zeros(3)
        return np.concatenate([v, [0.0, 0.084]])
