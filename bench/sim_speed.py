"""Simulation benchmarks: physics speed, render rate, perception error, MPC step time, scripted
success rates.

Usage::

    python bench/sim_speed.py                 # speed, perception, MPC step time (~2 min)
    python bench/sim_speed.py --success 100   # also scripted success rates over 100 seeds

Prints markdown tables (recorded in bench/README.md). Single process, one core. Numbers
depend on the machine and its load; run it on an idle machine for reportable figures.
"""

from __future__ import annotations

import argparse
import math
import platform
import time

import numpy as np

from stepstl.perception import pose_errors, wrap_yaw
from stepstl.sim.env import make_env
from stepstl.sim.scripted import DEMO_TASKS, run_task


def physics_speed(seconds: float = 20.0) -> dict[str, float]:
    """Real-time factor of physics + Cartesian control (IK every 20 ms), no rendering."""
    env = make_env("stack3")
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    steps = int(seconds / env.config.dt)
    lo, hi = np.array(env.scenario.workspace_lo), np.array(env.scenario.workspace_hi)
    targets = rng.uniform(lo + [0.1, 0.05, 0.05], hi - [0.1, 0.05, 0.1], (steps // 50 + 1, 3))
    t0 = time.perf_counter()
    for k in range(steps):
        env.step(np.array([*targets[k // 50], 0.5, 0.084 * (k // 100 % 2)]))
    wall = time.perf_counter() - t0
    out = {"random reaching": env.time / wall}
    env.reset(seed=0)
    t0 = time.perf_counter()
    run_task("stack", env)
    out["scripted 3-cube stack"] = env.time / (time.perf_counter() - t0)
    env = make_env("tabletop")
    env.reset(seed=0)
    t0 = time.perf_counter()
    for k in range(steps // 4):
        env.step(np.array([*targets[k // 50], 0.5, 0.084]))
    out["random reaching, tabletop (9 objects)"] = env.time / (time.perf_counter() - t0)
    return out


def render_rate(n: int = 200) -> list[tuple[str, str, bool, float]]:
    """Frames per second for each camera and mode at 128x128 on the tabletop."""
    env = make_env("tabletop")
    env.reset(seed=0)
    rows = []
    for shadows in (False, True):
        r = env.renderer((128, 128), shadows=shadows)
        for cam in ("front", "top", "wrist"):
            for mode in ("rgb", "depth", "segmentation"):
                if shadows and mode != "rgb":
                    continue
                fn = getattr(r, mode)
                fn(env.data, cam)
                t0 = time.perf_counter()
                for _ in range(n if mode == "rgb" else n // 2):
                    fn(env.data, cam)
                rows.append((cam, mode, shadows,
                             (n if mode == "rgb" else n // 2) / (time.perf_counter() - t0)))
    return rows


def perception_error(seeds: int = 20) -> list[tuple[str, float, float, float, float, float]]:
    """Position error (mm) and cube yaw error (deg) of perception from a camera."""
    rows = []
    for name, camera, size in (("tabletop", "top", (256, 256)), ("stack3", "top", (256, 256)),
                               ("chest_obstacle", "top", (256, 256)),
                               ("stacked2", "top", (256, 256)),
                               ("tabletop", "front", (320, 240)),
                               ("tabletop", "top", (128, 128))):
        env = make_env(name)
        errs, yaw_errs, times = [], [], []
        for s in range(seeds):
            env.reset(seed=s)
            truth = env.observe()
            t0 = time.perf_counter()
            seen = env.perceive(camera, size)
            times.append(time.perf_counter() - t0)
            errs += list(pose_errors(seen, truth).values())
            for e in seen.entities:
                if e.label.category == "cube":
                    d = wrap_yaw(e.pose.yaw - truth.get(e.name).pose.yaw, math.pi / 2)
                    yaw_errs.append(abs(math.degrees(d)))
        e = np.array(errs) * 1000
        rows.append((f"{name}, {camera} {size[0]}x{size[1]}", float(e.mean()),
                     float(np.percentile(e, 95)), float(e.max()),
                     float(max(yaw_errs)), 1000 * float(np.median(times))))
    return rows


REACH_AVOID = {  # tests/runtime/test_sim.py's task: the straight line crosses the stove's keep-out
    "instruction": "move to the point avoiding the stove",
    "subtasks": [{"skill": "move_to", "params": {"point": [-0.1, 0.52, 0.15]},
                  "description": "move to the point",
                  "constraints": [{"kind": "deadline", "by": 5}]}],
    "constraints": [{"kind": "avoid", "applies_to": ["stove"], "text": "avoiding the stove"}],
}


def mpc_step_time(runs: int = 3) -> list[float]:
    """Median MPC ``act`` time (s) per step of the reach-avoid task in the tabletop, per run.

    The target is < 0.2 s per step (it was an assert in tests/runtime/test_sim.py).
    """
    import tempfile
    from pathlib import Path

    from stepstl.compiler import compile_plan
    from stepstl.runtime import MpcExecutor, RunConfig, run
    from stepstl.skills import default_catalog

    env = make_env("tabletop", control="velocity")
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(runs):
            env.reset(seed=0)
            plan = compile_plan(REACH_AVOID, default_catalog(), env.observe())
            ep = run(plan, env, {"mpc": MpcExecutor()}, seed=0,
                     config=RunConfig(history_path=Path(tmp) / f"h{k}.jsonl", max_steps=200))
            out.append(ep.median_act_time_s)
    env.close()
    return out


def success_rates(n: int) -> list[tuple[str, int, int, dict[str, int]]]:
    """Scripted task success over seeds 0..n-1, with each controller."""
    rows = []
    for task, mode in [(t, m) for m in ("ik", "osc") for t in sorted(DEMO_TASKS)]:
        env = make_env(DEMO_TASKS[task][0], controller={"mode": mode})
        ok, fails = 0, {}
        for s in range(n):
            env.reset(seed=s)
            r = run_task(task, env)
            ok += r.ok
            if not r.ok:
                fails[r.outcome.value] = fails.get(r.outcome.value, 0) + 1
        rows.append((f"{task} ({mode})", ok, n, fails))
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--success", type=int, default=0, help="seeds for scripted success rates")
    ap.add_argument("--seconds", type=float, default=20.0, help="simulated seconds for speed")
    args = ap.parse_args()
    print(f"machine: {platform.processor() or platform.machine()}, python "
          f"{platform.python_version()}\n")
    print("| physics + control (no rendering) | x real time |\n|---|---|")
    for k, v in physics_speed(args.seconds).items():
        print(f"| {k} | {v:.1f} |")
    print("\n| camera | image | shadows | fps at 128x128 |\n|---|---|---|---|")
    for cam, mode, sh, fps in render_rate():
        print(f"| {cam} | {mode} | {'on' if sh else 'off'} | {fps:.0f} |")
    print("\n| scene, camera (20 seeds) | mean mm | p95 mm | max mm | "
          "max cube yaw err deg | ms per frame |\n|---|---|---|---|---|---|")
    for name, mean, p95, mx, yaw, ms in perception_error():
        print(f"| {name} | {mean:.2f} | {p95:.2f} | {mx:.2f} | {yaw:.1f} | {ms:.0f} |")
    times = mpc_step_time()
    print("\n| MPC act time per step, reach-avoid in the tabletop | median s | target |\n"
          "|---|---|---|")
    print(f"| {len(times)} runs (median of the runs' medians) | {np.median(times):.3f} | "
          f"< 0.2 |")
    if args.success:
        print("\n| scripted task | successes | seeds | failures |\n|---|---|---|---|")
        for task, ok, n, fails in success_rates(args.success):
            print(f"| {task} | {ok} ({100 * ok / n:.0f}%) | {n} | {fails or '-'} |")


if __name__ == "__main__":
    main()
