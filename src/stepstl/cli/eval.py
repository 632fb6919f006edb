"""``stepstl eval rq1|rq3|suite``: run an experiment's trials and write its report.

Trials of every task of the experiment (``stepstl/eval/tasks/*.yaml``) x arm x seed run in a
process pool (``--workers``); results append to ``OUT/results.jsonl`` keyed by
(task, arm, seed), so a rerun with the same ``--out`` skips finished trials and an interrupted
run loses nothing. ``OUT/<experiment>.md`` and ``.csv`` hold the rates with Wilson 95 %
intervals; ``OUT/trials/<task>/<arm>-<seed>/history.jsonl`` each trial's history.
"""

from __future__ import annotations

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``eval`` command."""
    p = subparsers.add_parser(
        "eval", help="run an evaluation experiment (rq1, rq3, suite) and report success rates",
        description="Run every task of an experiment for --trials seeds per arm in a process "
                    "pool, judge each trial with the ground-truth oracle and write a markdown "
                    "+ CSV report with Wilson 95 %% intervals. Resumable: a rerun with the same "
                    "--out skips finished trials.")
    p.add_argument("experiment", choices=("rq1", "rq2", "rq3", "suite"))
    p.add_argument("--trials", type=int, default=10, help="seeds per task and arm (10)")
    p.add_argument("--workers", type=int, default=1, help="worker processes (1)")
    p.add_argument("--seed", type=int, default=0, help="first seed; trials use seed..seed+N-1 (0)")
    p.add_argument("--arms", default="stl",
                   help="comma-separated arms: stl, stl-norecall, cost (the VLM-MPC-Cost "
                        "baseline), cost-norecall (stl)")
    p.add_argument("--ray", default=None, metavar="ADDRESS|auto",
                   help="run the trials as Ray tasks: 'auto' (RAY_ADDRESS or a local "
                        "cluster), 'local', or a cluster address; needs the 'ray' extra")
    p.add_argument("--tasks", default=None,
                   help="comma-separated task ids of the experiment to run (all)")
    p.add_argument("--out", required=True, help="results folder (created; reused to resume)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--policy", default=None,
                   help="rq2: the pick policy checkpoint (stepstl policy train --out)")
    p.add_argument("--switch-threshold", type=float, default=0.025,
                   help="rq2: safety margin (m) below which MPC takes over (0.025)")
    p.set_defaults(func=_eval)


def _eval(args: argparse.Namespace) -> int:
    if args.experiment == "rq2":
        from stepstl.eval.rq2 import cli_main

        return cli_main(args)
    from stepstl.errors import EvalError
    from stepstl.eval.report import rates, write_report
    from stepstl.eval.runner import run_trials, trial_plan
    from stepstl.eval.tasks import builtin_tasks

    tasks = builtin_tasks(args.experiment)
    if args.tasks:
        wanted = [t.strip() for t in args.tasks.split(",") if t.strip()]
        have = {t.id for t in tasks}
        bad = [w for w in wanted if w not in have]
        if bad:
            raise EvalError(f"no task(s) {', '.join(bad)} in experiment {args.experiment}; its "
                            f"tasks: {', '.join(sorted(have)) or 'none'}")
        tasks = [t for t in tasks if t.id in wanted]
    if not tasks:
        raise EvalError(f"experiment {args.experiment} has no task files yet under "
                        "stepstl/eval/tasks/; add some or choose rq1")
    arms = [a.strip() for a in args.arms.split(",") if a.strip()]
    plan = trial_plan(tasks, arms, args.trials, args.seed)
    results = run_trials(plan, args.out, workers=args.workers, progress=not args.quiet,
                         ray=args.ray)
    md = write_report(results, args.out, args.experiment)
    for r in rates(results, "group"):
        lo, hi = r.interval
        print(f"{r.label:18s} {r.arm:14s} {r.k}/{r.n}  Wilson 95 % {lo:.0%}-{hi:.0%}")
    print(f"report: {md}")
    return 0 if all(r.safe_success for r in results) else 1
