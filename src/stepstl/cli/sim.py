"""``stepstl sim``: render a scenario, run a scripted demonstration."""

from __future__ import annotations

import argparse
import sys

from stepstl.errors import SimError, fresh_output


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size must look like 320x240, got {text!r}") from None
    if w < 8 or h < 8 or w > 4096 or h > 4096:
        raise argparse.ArgumentTypeError(f"size must be between 8x8 and 4096x4096, got {text!r}")
    return w, h


def register(subparsers) -> None:
    """Add the ``sim`` command with ``view`` and ``demo`` subcommands."""
    sim = subparsers.add_parser("sim", help="MuJoCo tabletop simulation",
                                description="MuJoCo tabletop simulation.")
    sub = sim.add_subparsers(dest="sim_command", metavar="SUBCOMMAND")
    sub.required = True

    view = sub.add_parser("view", help="render a scenario to an image",
                          description="Render a scenario (YAML path or built-in name) to a PNG.")
    view.add_argument("scenario", help="scenario YAML path or built-in name (e.g. tabletop)")
    view.add_argument("--out", required=True, help="output image path (.png)")
    view.add_argument("--seed", type=int, default=None,
                      help="layout seed (default: the scenario's)")
    view.add_argument("--camera", default="all", choices=("front", "top", "wrist", "all"),
                      help="camera to render; 'all' tiles front, top and wrist")
    view.add_argument("--size", type=_size, default=(480, 360), help="per-camera WxH (480x360)")
    view.add_argument("--force", action="store_true", help="overwrite --out if it exists")
    view.set_defaults(func=_view)

    demo = sub.add_parser("demo", help="run a scripted demonstration",
                          description="Run a scripted task and optionally write a video and a "
                                      "recorded demonstration.")
    demo.add_argument("task", choices=("stack", "pick_place"), help="scripted task")
    demo.add_argument("--seed", type=int, default=0, help="layout seed (0)")
    demo.add_argument("--scenario", default=None,
                      help="scenario path or name (default: stack3 / pick_place)")
    demo.add_argument("--video", default=None, help="write a video (.mp4 or .gif)")
    demo.add_argument("--video-size", type=_size, default=(320, 240),
                      help="per-camera video frame WxH (320x240); front and wrist side by side")
    demo.add_argument("--record", default=None, help="write a demonstration (.npz)")
    demo.add_argument("--transit-height", type=float, default=None,
                      help="tcp height for moves between pick and place, m (0.16); below the "
                           "stack top the carried cube knocks the stack over")
    demo.add_argument("--control", default="position", choices=("position", "velocity"),
                      help="action space of the environment")
    demo.add_argument("--controller", default="ik", choices=("ik", "osc"),
                      help="IK onto joint servos (ik) or operational-space torque control (osc)")
    demo.add_argument("--force", action="store_true",
                      help="overwrite --video / --record files that exist")
    demo.set_defaults(func=_demo)


def _view(args: argparse.Namespace) -> int:
    import numpy as np

    from stepstl.errors import require_package
    from stepstl.sim.env import make_env

    iio = require_package("imageio.v3", extra="sim", purpose="writing images")
    fresh_output(args.out, overwrite=args.force)
    env = make_env(args.scenario)
    env.reset(seed=args.seed if args.seed is not None else env.scenario.seed)
    cams = ("front", "top", "wrist") if args.camera == "all" else (args.camera,)
    r = env.renderer(args.size, shadows=True)
    image = np.concatenate([r.rgb(env.data, c) for c in cams], axis=1)
    try:
        iio.imwrite(args.out, image)
    except (OSError, ValueError) as exc:
        raise SimError(f"could not write {args.out!r}: {exc}") from None
    env.close()
    print(f"wrote {args.out} ({image.shape[1]}x{image.shape[0]}, scenario "
          f"{env.scenario.name!r}, seed {env.layout_seed}, cameras {', '.join(cams)})")
    return 0


def _demo(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from stepstl.sim.env import make_env
    from stepstl.sim.recorder import DemoRecorder, VideoRecorder
    from stepstl.sim.scripted import DEMO_TASKS, SkillConfig, run_task

    for path in (args.video, args.record):  # refuse before spending time on the run
        if path is not None:
            fresh_output(path, overwrite=args.force)
    scenario = args.scenario or DEMO_TASKS[args.task][0]
    env = make_env(scenario, control=args.control, controller={"mode": args.controller})
    obs, _ = env.reset(seed=args.seed)
    config = SkillConfig()
    if args.transit_height is not None:
        if not 0.0 < args.transit_height <= env.scenario.workspace_hi[2]:
            raise SimError(f"--transit-height must be in (0, {env.scenario.workspace_hi[2]}] m, "
                           f"got {args.transit_height}")
        config = replace(config, transit_height=args.transit_height)
    hooks = []
    video = VideoRecorder(env, size=args.video_size) if args.video else None
    if video is not None:
        video.capture()
        hooks.append(video.on_step)
    recorder = DemoRecorder(env) if args.record else None
    if recorder is not None:
        recorder.start(obs)
        hooks.append(recorder.on_step)

    def on_step(o, a) -> None:
        for h in hooks:
            h(o, a)

    result = run_task(args.task, env, config, on_step if hooks else None)
    print(f"{args.task} on {env.scenario.name!r} seed {args.seed}: {result.outcome.value} "
          f"after {result.steps} steps ({env.time:.1f} s simulated)"
          + (f" - {result.detail}" if result.detail else ""))
    if video is not None:
        print(f"wrote {video.save(args.video, overwrite=args.force)}")
    if recorder is not None:
        saved = recorder.save(args.record, overwrite=args.force, task=args.task,
                              outcome=result.outcome.value)
        print(f"wrote {saved}")
    env.close()
    sys.stdout.flush()
    return 0 if result.ok else 1
