"""``stepstl policy train|eval``: behaviour cloning on demonstrations, and the policy alone."""

from __future__ import annotations

import argparse
import json
import sys


def register(subparsers) -> None:
    """Add the ``policy`` command with ``train`` and ``eval``."""
    p = subparsers.add_parser("policy", help="train and evaluate learned policies",
                              description="Behaviour-cloned System 1 policies.")
    sub = p.add_subparsers(dest="policy_command", metavar="SUBCOMMAND")
    sub.required = True
    t = sub.add_parser("train", help="behaviour cloning on a demonstration data set",
                       description="Train a small ResNet policy (front + wrist cameras + "
                                   "proprioception -> velocity and gripper command) on a data "
                                   "set from stepstl demos record; seeded, deterministic on CPU.")
    t.add_argument("demos", help="data set folder (stepstl demos record --out)")
    t.add_argument("--out", required=True, help="checkpoint file to write (.pt)")
    t.add_argument("--epochs", type=int, default=None, help="passes over the frames (8)")
    t.add_argument("--batch-size", type=int, default=None, help="frames per step (64)")
    t.add_argument("--lr", type=float, default=None, help="Adam learning rate (1e-3)")
    t.add_argument("--val-fraction", type=float, default=None,
                   help="share of episodes held out for validation (0.1)")
    t.add_argument("--seed", type=int, default=0, help="training seed (0)")
    t.add_argument("--threads", type=int, default=None, help="torch threads (2)")
    t.add_argument("--frame-stride", type=int, default=None,
                   help="train on every k-th frame of each episode (2)")
    t.add_argument("--force", action="store_true", help="overwrite --out")
    t.add_argument("--quiet", action="store_true", help="no progress bar")
    t.set_defaults(func=_train)

    e = sub.add_parser("eval", help="run the policy alone on held-out layouts",
                       description="Run the policy alone (no STL, no MPC) on --trials layout "
                                   "seeds and count the picks that lift the cube out of its "
                                   "support (ground truth from the simulator).")
    e.add_argument("checkpoint", help="policy checkpoint (.pt)")
    e.add_argument("--scenario", default="chest_obstacle", help="scenario (chest_obstacle)")
    e.add_argument("--no-obstacle", action="store_true", help="remove the scenario's obstacles")
    e.add_argument("--trials", type=int, default=30, help="layouts (30)")
    e.add_argument("--seed", type=int, default=1000,
                   help="first layout seed (1000: disjoint from the demos' 0..N-1)")
    e.add_argument("--max-steps", type=int, default=500, help="steps per trial (500)")
    e.add_argument("--threads", type=int, default=1, help="torch threads (1)")
    e.add_argument("--json", default=None, help="also write the per-trial results here")
    e.add_argument("--force", action="store_true", help="overwrite --json")
    e.add_argument("--quiet", action="store_true", help="no progress bar")
    e.set_defaults(func=_eval)


def _bar(total: int | None, desc: str, quiet: bool, unit: str = "it"):
    from stepstl.errors import require_package

    tqdm = require_package("tqdm", extra="sim", purpose="the progress bar")
    return tqdm.tqdm(total=total, desc=desc, unit=unit, file=sys.stderr,
                     disable=quiet or not sys.stderr.isatty())


def _train(args: argparse.Namespace) -> int:
    import time
    from dataclasses import replace

    from stepstl.errors import fresh_output
    from stepstl.policy.train import TrainConfig, save_checkpoint, train

    fresh_output(args.out, overwrite=args.force)  # refuse before training
    cfg = TrainConfig()
    for key in ("epochs", "batch_size", "lr", "val_fraction", "threads", "frame_stride"):
        if getattr(args, key) is not None:
            cfg = replace(cfg, **{key: getattr(args, key)})
    cfg = replace(cfg, seed=args.seed)
    bar = _bar(None, "train", args.quiet, "batch")
    epoch = [1]

    def progress(b: int, n: int, loss: float) -> None:
        if bar.total != n * cfg.epochs:
            bar.reset(total=n * cfg.epochs)
        bar.set_description(f"epoch {epoch[0]}/{cfg.epochs}")
        bar.set_postfix_str(f"loss {loss:.4f}", refresh=False)
        bar.update(1)

    def on_epoch(e) -> None:
        epoch[0] = e.epoch + 1
        bar.write(f"epoch {e.epoch}: train loss {e.train_loss:.4f}, val loss "
                  f"{e.val_loss:.4f} ({e.seconds:.1f} s)")

    t0 = time.perf_counter()
    try:
        result = train(args.demos, cfg, progress=progress, on_epoch=on_epoch)
    finally:
        bar.close()
    path = save_checkpoint(result.policy, args.out, overwrite=args.force)
    last = result.log[-1]
    print(f"trained {cfg.epochs} epochs in {time.perf_counter() - t0:.0f} s "
          f"({sum(e.seconds for e in result.log) / len(result.log):.1f} s/epoch) on "
          f"{len(result.train_episodes)} episodes, validated on {len(result.val_episodes)}: "
          f"train loss {last.train_loss:.4f}, val loss {last.val_loss:.4f}")
    print(f"wrote {path} (data set digest {result.policy.meta['dataset']['digest'][:12]})")
    return 0


def _eval(args: argparse.Namespace) -> int:
    from pathlib import Path

    from stepstl.errors import fresh_output
    from stepstl.policy.train import load_policy
    from stepstl.sim.policy_eval import evaluate_policy

    if args.json:
        fresh_output(args.json, overwrite=args.force)
    policy = load_policy(args.checkpoint)
    bar = _bar(args.trials, "trials", args.quiet, "trial")
    done = [0]

    def progress(r) -> None:
        done[0] += int(r.success)
        bar.set_postfix_str(f"picked {done[0]}", refresh=False)
        bar.update(1)

    try:
        results = evaluate_policy(policy, scenario=args.scenario, no_obstacle=args.no_obstacle,
                                  trials=args.trials, seed=args.seed, max_steps=args.max_steps,
                                  threads=args.threads, progress=progress)
    finally:
        bar.close()
    ok = sum(r.success for r in results)
    for r in results:
        if not r.success:
            print(f"  seed {r.seed}: {r.detail}")
    ms = [r.ms_per_step for r in results]
    print(f"policy alone on {args.scenario}{' without obstacles' if args.no_obstacle else ''}: "
          f"picked {ok}/{len(results)} (seeds {args.seed}..{args.seed + args.trials - 1}); "
          f"median {sorted(ms)[len(ms) // 2]:.1f} ms per step (render + inference)")
    if args.json:
        Path(args.json).write_text(json.dumps([r.to_dict() for r in results], indent=1) + "\n",
                                   encoding="utf-8")
        print(f"wrote {args.json}")
    return 0 if ok == len(results) else 1
