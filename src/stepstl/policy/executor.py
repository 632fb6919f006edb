""":class:`PolicyExecutor`: a trained policy as a System 1 executor of the runtime loop.

Every control step it renders the cameras the policy was trained on from the live environment
(through a :class:`Sensors` object, e.g. :class:`stepstl.sim.policy_eval.SimSensors`), reads
the proprioceptive state and returns the policy's action ``[vx, vy, vz, yaw_rate,
gripper_width]``, the same velocity command :class:`~stepstl.runtime.MpcExecutor` sends. The
loop monitors the subtask's STL formula on the observed signals whichever executor acts.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Protocol

import numpy as np

from stepstl.compiler.plan import PlanSubtask
from stepstl.policy.train import Policy, set_threads
from stepstl.stl.ast import Formula
from stepstl.world.scene import Scene
from stepstl.world.state import RobotState


class Sensors(Protocol):
    """What a policy observes of the live environment."""

    def images(self, cameras: tuple[str, ...],
               size: tuple[int, int]) -> dict[str, np.ndarray]: ...

    def state(self) -> np.ndarray: ...


class PolicyExecutor:
    """Runs a :class:`~stepstl.policy.train.Policy` on the runtime's ``Executor`` protocol.

    Args:
        policy: the trained policy (:func:`stepstl.policy.train.load_policy`).
        sensors: renders the policy's cameras and reads its state from the live environment.
        threads: torch intra-op threads for inference.

    Attributes:
        act_times: wall time of every step (render + inference), seconds.
    """

    def __init__(self, policy: Policy, sensors: Sensors, *, threads: int = 1) -> None:
        self.policy, self.sensors = policy, sensors
        self.act_times: list[float] = []
        set_threads(threads)

    def start(self, subtask: PlanSubtask, formula: Formula,
              past: Mapping[str, np.ndarray]) -> None:
        """Nothing to plan: the policy is memoryless (it acts on the current observation)."""

    def act(self, scene: Scene, state: RobotState, subtask: PlanSubtask,
            step: int) -> np.ndarray:
        t0 = time.perf_counter()
        images = self.sensors.images(self.policy.cameras, self.policy.image_size)
        action = self.policy.act(images, self.sensors.state())
        self.act_times.append(time.perf_counter() - t0)
        return action
