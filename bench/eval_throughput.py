"""Trials per minute of ``stepstl.eval`` with 1 and 2 worker processes.

Runs the same trials (``--task`` x seeds ``0..--trials-1``, arm ``stl``) once per worker count,
each into a fresh temporary results folder, and prints wall time and trials per minute. A trial
is a whole episode (plan, MPC, settle, oracle): minutes of CPU on this 2-core machine, so keep
``--trials`` small.

    PYTHONPATH=$PWD/src python bench/eval_throughput.py --task rq1_spatial_left_of_mug --trials 2
"""

from __future__ import annotations

import argparse
import tempfile
import time


def main() -> None:
    from stepstl.eval.runner import run_trials, trial_plan
    from stepstl.eval.tasks import builtin_tasks

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default="rq1_spatial_left_of_mug")
    ap.add_argument("--trials", type=int, default=2)
    ap.add_argument("--workers", default="1,2", help="comma-separated worker counts (1,2)")
    args = ap.parse_args()
    task = next(t for t in builtin_tasks() if t.id == args.task)
    plan = trial_plan([task], ["stl"], args.trials)
    print(f"{'workers':>7} {'trials':>6} {'wall s':>8} {'trials/min':>10} {'safe ok':>7}")
    for w in (int(x) for x in args.workers.split(",")):
        with tempfile.TemporaryDirectory() as out:
            t0 = time.perf_counter()
            results = run_trials(plan, out, workers=w, progress=False)
            wall = time.perf_counter() - t0
        ok = sum(r.safe_success for r in results)
        print(f"{w:>7} {len(results):>6} {wall:>8.1f} {60 * len(results) / wall:>10.2f} "
              f"{ok:>4}/{len(results)}")


if __name__ == "__main__":
    main()
