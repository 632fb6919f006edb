"""What breaks when perception is off, and by how much (issue 11).

``stepstl run``'s pipeline (rules planner, compile, STL-guided MPC, monitor, replanning) on
"put the red cube on the plate" in the ``pick_place`` scenario, with the perceived pose of one
entity shifted by a constant error at every perception update. The outcome is judged on the
simulator's ground truth after the world came to rest (1 s after the episode), not on what
perception reports:

- *cube error*: the red cube's perceived position is off by ``d`` along world x or y - does
  the grasp still hold?
- *plate error*: the plate's perceived position is off by ``d`` along x - how far from the
  plate's true centre does the cube end?

Usage::

    MUJOCO_GL=egl python bench/perception_offsets.py              # ~15 min on 2 shared cores
    MUJOCO_GL=egl python bench/perception_offsets.py --offsets 0 0.01

Prints a markdown table (recorded in bench/README.md).
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from stepstl.compiler import compile_plan
from stepstl.perception import PerceivedEnv, PerceptionConfig
from stepstl.planner import PlanRequest, make_planner
from stepstl.runtime import MpcExecutor, Replanner, RunConfig, run
from stepstl.sim.env import make_env
from stepstl.world import Pose

INSTRUCTION = "put the red cube on the plate"


class ShiftedEnv(PerceivedEnv):
    """PerceivedEnv whose estimate of ``name`` is off by ``shift`` (m) after every update."""

    def __init__(self, env, name: str, shift: tuple[float, float, float]) -> None:
        super().__init__(env, PerceptionConfig())
        self.name, self.shift = name, shift

    def update(self):
        upd = super().update()
        e = self._entities.get(self.name)
        if e is not None and self.name in upd.seen:
            p = tuple(a + b for a, b in zip(e.pose.position, self.shift))
            self._entities[self.name] = replace(e, pose=Pose(p, e.pose.yaw))
        return upd


def trial(name: str, shift: tuple[float, float, float], seed: int = 0) -> dict:
    env = make_env("pick_place", control="velocity")
    env.reset(seed=seed)
    start = env.observe().get("red_cube").pose.position
    penv = ShiftedEnv(env, name, shift)
    penv.start()
    scene = penv.observe()
    planner = make_planner("rules")
    request = PlanRequest(INSTRUCTION, scene)
    spec = planner.plan(request)
    plan = compile_plan(spec, request.catalog, scene)
    with tempfile.TemporaryDirectory() as tmp:
        ep = run(plan, penv, {"mpc": MpcExecutor(dt=plan.dt)}, seed=seed, reset=False,
                 config=RunConfig(history_path=Path(tmp) / "h.jsonl", max_steps=600,
                                  max_recalls=2),
                 recall=Replanner(planner, request, spec))
    for _ in range(50):  # 1 s for a released cube to come to rest (arm still, gripper open)
        env.step([0.0, 0.0, 0.0, 0.0, 0.084])
    truth = env.observe()
    cube, plate = truth.get("red_cube").pose.position, truth.get("plate").pose.position
    off = math.hypot(cube[0] - plate[0], cube[1] - plate[1])
    on = off < truth.get("plate").geometry.radius and cube[2] < plate[2] + 0.04
    recalls = sum(e.kind.value == "replan" for e in ep.events)
    env.close()
    moved = math.dist(cube, start)
    return {"status": ep.status.value, "on_plate": on, "offset_mm": 1000 * off,
            "z_mm": 1000 * cube[2], "moved_mm": 1000 * moved, "recalls": recalls,
            "steps": ep.steps}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--offsets", type=float, nargs="+", default=[0.0, 0.01, 0.02, 0.03],
                    help="perception errors to inject (m)")
    ap.add_argument("--cases", nargs="+", default=["red_cube:x", "red_cube:y", "plate:x"],
                    help="entity:axis pairs to shift")
    ap.add_argument("--no-baseline", action="store_true", help="skip the run without error")
    args = ap.parse_args()
    print("| perceived error | episode (monitor) | cube on plate (truth) | cube to plate centre "
          "mm | cube z mm | cube moved mm | recalls | steps |\n|---|---|---|---|---|---|---|---|")
    t0 = time.perf_counter()
    cases = [tuple(c.split(":")) for c in args.cases]
    for name, axis in cases:
        for d in args.offsets:
            if d == 0 and ((name, axis) != cases[0] or args.no_baseline):
                continue  # one baseline
            shift = (d, 0.0, 0.0) if axis == "x" else (0.0, d, 0.0)
            r = trial(name, shift)
            label = "none" if d == 0 else f"{name} {1000 * d:g} mm along {axis}"
            print(f"| {label} | {r['status']} | {'yes' if r['on_plate'] else 'no'} | "
                  f"{r['offset_mm']:.1f} | {r['z_mm']:.0f} | {r['moved_mm']:.0f} | "
                  f"{r['recalls']} | {r['steps']} |", flush=True)
    print(f"\n({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
