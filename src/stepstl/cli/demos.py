"""``stepstl demos record``: scripted expert demonstrations as a LeRobot-style data set."""

from __future__ import annotations

import argparse
import sys

from stepstl.cli.sim import _size


def register(subparsers) -> None:
    """Add the ``demos`` command with its ``record`` subcommand."""
    p = subparsers.add_parser("demos", help="record demonstrations for learned policies",
                              description="Demonstration data sets for behaviour cloning.")
    sub = p.add_subparsers(dest="demos_command", metavar="SUBCOMMAND")
    sub.required = True
    r = sub.add_parser(
        "record", help="record scripted expert picks",
        description="Record scripted expert picks of the scenario's cube (front and wrist RGB, "
                    "proprioception, the commanded velocity action at the control rate) into a "
                    "data set folder in the LeRobot layout (meta/info.json, meta/stats.json, "
                    "meta/episodes.jsonl, data/chunk-000/episode_*.npz). Failed demos are "
                    "dropped and counted.")
    r.add_argument("--scenario", default="chest_obstacle", help="scenario (chest_obstacle)")
    r.add_argument("--no-obstacle", action="store_true", help="remove the scenario's obstacles")
    r.add_argument("--episodes", type=int, default=30, help="demonstrations asked for (30)")
    r.add_argument("--seed", type=int, default=0, help="first layout seed (0)")
    r.add_argument("--size", type=_size, default=(96, 96), help="image WxH (96x96)")
    r.add_argument("--noise", type=float, default=0.03,
                   help="velocity noise (std, m/s) added to the executed command while the "
                        "expert's command is recorded (0.03)")
    r.add_argument("--out", required=True, help="data set folder (new or empty)")
    r.add_argument("--force", action="store_true", help="replace a non-empty --out")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.set_defaults(func=_record)


def _record(args: argparse.Namespace) -> int:
    import time

    from stepstl.errors import require_package
    from stepstl.policy.dataset import read_info
    from stepstl.sim.demos import record_pick_demos

    if not args.force:  # refuse before spending minutes on the recording
        from pathlib import Path

        from stepstl.errors import OutputExistsError

        out = Path(args.out)
        if out.exists() and (not out.is_dir() or any(out.iterdir())):
            raise OutputExistsError(f"--out {args.out!r} exists and is not empty; choose "
                                    "another folder, delete it, or pass --force")
    tqdm = require_package("tqdm", extra="sim", purpose="the progress bar")
    bar = tqdm.tqdm(total=args.episodes, desc="demos", unit="ep", file=sys.stderr,
                    disable=args.quiet or not sys.stderr.isatty())
    kept = 0

    def progress(done: int, ok: bool) -> None:
        nonlocal kept
        kept += int(ok)
        bar.set_postfix_str(f"kept {kept}, dropped {done - kept}", refresh=False)
        bar.update(1)

    t0 = time.perf_counter()
    try:
        result = record_pick_demos(args.out, scenario=args.scenario,
                                   no_obstacle=args.no_obstacle, episodes=args.episodes,
                                   seed=args.seed, size=args.size, noise=args.noise,
                                   overwrite=args.force, progress=progress)
    finally:
        bar.close()
    info = read_info(args.out)
    print(f"recorded {len(result.kept)}/{args.episodes} demos ({info.frames} frames at "
          f"{info.fps:g} fps, cameras {', '.join(info.cameras)} {info.image_size[0]}x"
          f"{info.image_size[1]}) in {time.perf_counter() - t0:.0f} s; dropped "
          f"{len(result.dropped)}" + "".join(f"\n  seed {s}: {w}" for s, w in result.dropped))
    print(f"wrote {args.out} (digest {info.digest[:12]})")
    return 0 if result.kept else 1
