"""Perception accuracy against the simulator's ground truth (issue 11).

For every built-in scenario and camera, over ``--layouts`` randomized layouts (reset seeds
0..N-1), with Gaussian depth noise of ``--noise`` metres added to the rendered depth, the
perception pipeline (segmentation channel, label channel words, poses and sizes from the
back-projected points) is compared entity by entity with ``env.observe()``:

- position error (3-D, mm), radius error (footprint radius, mm) and height error (mm);
- how many entities were detected;
- how many the heuristic labeler (colour and shape measured on the image) names right.

Two occlusion cases get their own rows: *stacked* (the lower cubes of the ``stacked2``
scenario, whose top faces the cube on them hides) and *carried* (a cube lifted by the scripted
gripper in ``pick_place``, ``--carried`` picks per camera: the single-frame estimate of the
partly hidden cube, and the :class:`~stepstl.perception.PerceivedEnv` estimate that follows
the gripper).

Usage::

    MUJOCO_GL=egl python bench/perception_accuracy.py               # 50 layouts, ~10 min
    MUJOCO_GL=egl python bench/perception_accuracy.py --layouts 5   # a quick look

Prints markdown tables (recorded in bench/README.md).
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np

from stepstl.perception import (
    LabelChannelLabeler,
    PerceivedEnv,
    PerceptionConfig,
    SegmentationChannelSegmenter,
    detect,
)
from stepstl.perception.heuristic import HeuristicLabeler
from stepstl.sim import ScriptedSkills
from stepstl.sim.env import make_env
from stepstl.sim.scenario import builtin_scenarios

CAMERAS = {"front": (320, 240), "top": (256, 256)}


def noisy(frame, sigma: float, rng: np.random.Generator):
    if sigma <= 0:
        return frame
    depth = frame.depth + rng.normal(0.0, sigma, frame.depth.shape)
    return replace(frame, depth=depth)


def errors(dets, truth, names=None):
    """(position, radius, height) errors in mm of the detections of ``names`` (all if None)."""
    out = []
    for d in dets:
        e = d.entity()
        if e.name not in truth or (names is not None and e.name not in names):
            continue
        t = truth.get(e.name)
        out.append((1000 * float(np.linalg.norm(np.subtract(e.pose.position, t.pose.position))),
                    1000 * abs(e.geometry.radius - t.geometry.radius),
                    1000 * abs(e.geometry.height - t.geometry.height)))
    return out


def stats(values):
    if not values:
        return "-", "-"
    return f"{np.median(values):.1f}", f"{np.percentile(values, 95):.1f}"


def row(name, errs, seen, total, named=None, ms=None):
    pos, rad, hgt = ([e[i] for e in errs] for i in range(3))
    cells = [name, f"{seen}/{total}", *stats(pos), *stats(rad), *stats(hgt)]
    cells.append("-" if named is None else f"{100 * named[0] / max(named[1], 1):.0f}%")
    cells.append("-" if ms is None else f"{ms:.0f}")
    return "| " + " | ".join(cells) + " |"


HEADER = ("| scenario, camera | detected | pos median | pos p95 | radius median | radius p95 | "
          "height median | height p95 | heuristic names | ms/frame |\n"
          "|---|---|---|---|---|---|---|---|---|---|")


def layouts(n: int, sigma: float) -> list[str]:
    rows = []
    heur = HeuristicLabeler()
    for scenario in builtin_scenarios():
        env = make_env(scenario)
        for camera, size in CAMERAS.items():
            rng = np.random.default_rng(0)
            errs, seen, total, named, wall = [], 0, 0, [0, 0], 0.0
            for seed in range(n):
                env.reset(seed=seed)
                truth = env.observe()
                t0 = time.perf_counter()
                frame = noisy(env.camera_frame(camera, size), sigma, rng)
                dets = detect(frame, SegmentationChannelSegmenter(),
                              LabelChannelLabeler(env.label_texts()))
                wall += time.perf_counter() - t0
                errs += errors(dets, truth)
                seen += len(dets)
                total += len(truth.entities)
                names = env.index.object_names
                for inst in SegmentationChannelSegmenter().segment(frame):
                    lab = heur.label(frame, inst)
                    named[0] += lab is not None and lab.name == names[inst.instance_id]
                    named[1] += 1
            rows.append(row(f"{scenario}, {camera}", errs, seen, total, named, 1000 * wall / n))
        env.close()
    return rows


def stacked(n: int, sigma: float) -> list[str]:
    """The cubes under other cubes in ``stacked2``."""
    rows = []
    env = make_env("stacked2")
    for camera, size in CAMERAS.items():
        rng = np.random.default_rng(1)
        errs, seen, total = [], 0, 0
        for seed in range(n):
            env.reset(seed=seed)
            truth = env.observe()
            lower = set()
            for a in truth.entities:
                for b in truth.entities:
                    if a is not b and np.hypot(*np.subtract(a.pose.position[:2],
                                                            b.pose.position[:2])) < 0.02 \
                            and b.pose.position[2] > a.pose.position[2] + 0.03:
                        lower.add(a.name)
            frame = noisy(env.camera_frame(camera, size), sigma, rng)
            dets = detect(frame, SegmentationChannelSegmenter(),
                          LabelChannelLabeler(env.label_texts()))
            errs += errors(dets, truth, lower)
            seen += sum(d.label.name in lower for d in dets)
            total += len(lower)
        rows.append(row(f"stacked2 lower cubes, {camera}", errs, seen, total))
    env.close()
    return rows


def carried(n: int, sigma: float) -> list[str]:
    """A cube held up by the gripper: one frame alone, and PerceivedEnv following the grasp."""
    rows = []
    env = make_env("pick_place")
    for camera, size in CAMERAS.items():
        rng = np.random.default_rng(2)
        single, followed, seen, total = [], [], 0, 0
        for seed in range(n):
            penv = PerceivedEnv(env, PerceptionConfig(camera=camera, image_size=size, every=10))
            penv.reset(seed=seed)
            if not ScriptedSkills(penv).pick("red_cube").ok:
                continue
            truth = env.observe()
            frame = noisy(env.camera_frame(camera, size), sigma, rng)
            dets = detect(frame, SegmentationChannelSegmenter(),
                          LabelChannelLabeler(env.label_texts()))
            single += errors(dets, truth, {"red_cube"})
            seen += any(d.label.name == "red_cube" for d in dets)
            total += 1
            e = penv.observe().get("red_cube")
            t = truth.get("red_cube")
            followed.append((1000 * float(np.linalg.norm(np.subtract(e.pose.position,
                                                                     t.pose.position))),
                             1000 * abs(e.geometry.radius - t.geometry.radius),
                             1000 * abs(e.geometry.height - t.geometry.height)))
        rows.append(row(f"carried cube, {camera}, one frame", single, seen, total))
        rows.append(row(f"carried cube, {camera}, PerceivedEnv (follows the gripper)",
                        followed, len(followed), total))
    env.close()
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--layouts", type=int, default=50, help="layouts per scenario and camera")
    ap.add_argument("--noise", type=float, nargs="+", default=[0.0, 0.002],
                    help="depth noise standard deviations (m)")
    ap.add_argument("--carried", type=int, default=20,
                    help="scripted picks per camera for the carried-cube rows")
    args = ap.parse_args()
    for sigma in args.noise:
        t0 = time.perf_counter()
        print(f"\n### Depth noise {1000 * sigma:g} mm, {args.layouts} layouts (errors in mm)\n")
        print(HEADER)
        for part in (lambda: layouts(args.layouts, sigma), lambda: stacked(args.layouts, sigma),
                     lambda: carried(args.carried, sigma)):
            for line in part():
                print(line, flush=True)
        print(f"\n({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
