"""Speed of the learned pick policy: inference per control step and training per epoch.

    MUJOCO_GL=egl PYTHONPATH=src python bench/policy_speed.py DEMOS POLICY.pt [--steps 200]

Inference: on the ``chest_obstacle`` scene without the obstacle, per control step the time to
render the policy's cameras (front + wrist at its image size) and the time of the network's
forward pass, medians over ``--steps`` steps of the policy acting (1 torch thread). Training:
one epoch of the default :class:`~stepstl.policy.train.TrainConfig` on DEMOS (2 threads).
Prints a markdown table; the load average is printed too (this machine is shared).
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("demos")
    ap.add_argument("policy")
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--no-train", action="store_true", help="skip the training epoch")
    args = ap.parse_args()

    from dataclasses import replace

    from stepstl.policy.train import TrainConfig, load_policy, set_threads, train
    from stepstl.sim import load_scenario, make_env
    from stepstl.sim.demos import without
    from stepstl.sim.policy_eval import SimSensors

    load0 = os.getloadavg()[0]
    set_threads(1)
    policy = load_policy(args.policy)
    env = make_env(without(load_scenario("chest_obstacle")), control="velocity")
    env.reset(seed=1000)
    sensors = SimSensors(env)
    render, infer = [], []
    for _ in range(args.steps):
        t0 = time.perf_counter()
        ims = sensors.images(policy.cameras, policy.image_size)
        t1 = time.perf_counter()
        a = policy.act(ims, sensors.state())
        t2 = time.perf_counter()
        env.step(a)
        render.append(t1 - t0)
        infer.append(t2 - t1)
    env.close()
    w, h = policy.image_size
    print(f"load average at start {load0:.2f}")
    print("| what | median | p90 |")
    print("|---|---|---|")
    print(f"| render {len(policy.cameras)} cameras {w}x{h} | {1000 * np.median(render):.2f} ms "
          f"| {1000 * np.percentile(render, 90):.2f} ms |")
    print(f"| policy forward (1 thread) | {1000 * np.median(infer):.2f} ms "
          f"| {1000 * np.percentile(infer, 90):.2f} ms |")
    if not args.no_train:
        cfg = replace(TrainConfig(), epochs=1)
        t0 = time.perf_counter()
        result = train(args.demos, cfg)
        print(f"| training epoch (stride {cfg.frame_stride}, batch {cfg.batch_size}, "
              f"{cfg.threads} threads) | {result.log[0].seconds:.1f} s | - |")
        print(f"(with loading the data set: {time.perf_counter() - t0:.1f} s)")
    print(f"load average at end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
