"""Long inputs and bounded memory (issue 16's targets), measured end to end.

    PYTHONPATH=src python bench/hardening.py                 # all three
    PYTHONPATH=src python bench/hardening.py --only monitor  # or: memory, clauses

- ``monitor``: ``stepstl monitor "G[0,1000](x >= -2)"`` on a 1e6-row CSV trace at dt 0.01 (a
  1e5-step horizon), wall time of the whole command in a fresh process (target < 5 s), against
  ``G[0,1](...)`` on the same file.
- ``memory``: ``stepstl run-spec`` of the reach-around-the-stove spec with its deadline raised
  to 5, 60 and 200 s, peak RSS of the process (target < 1.5 GB at 200 s). ``--max-steps``
  bounds each run (the memory used to be allocated by the first solves already).
- ``clauses``: the offline formalizer on ``wait for 1 second`` repeated N times (N clauses),
  planning time (target: 4000 clauses under 1 s; the formalizer's item).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _stepstl(args: list[str], env: dict | None = None) -> tuple[int, float, float, float]:
    """Run ``stepstl ARGS`` in a fresh process: (status, wall s, CPU s, its peak RSS in GB).

    CPU time is what the process itself used: on a machine shared with other jobs the wall
    time also counts the waiting."""
    code = ("import atexit, resource, sys\n"
            "def _usage():\n"
            "    r = resource.getrusage(resource.RUSAGE_SELF)\n"
            "    print('USAGE', r.ru_maxrss, r.ru_utime + r.ru_stime, file=sys.stderr)\n"
            "atexit.register(_usage)\n"
            "from stepstl.cli import main\nsys.exit(main(sys.argv[1:]))")
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True,
                          env={**os.environ, "MUJOCO_GL": "egl", **(env or {})})
    wall = time.perf_counter() - start
    if proc.returncode not in (0, 1):
        print(proc.stderr[-2000:], file=sys.stderr)
    usage = [line.split()[1:] for line in proc.stderr.splitlines() if line.startswith("USAGE")]
    if not usage:
        return proc.returncode, wall, float("nan"), float("nan")
    return proc.returncode, wall, float(usage[-1][1]), int(usage[-1][0]) / 2 ** 20


def bench_monitor(tmp: Path) -> None:
    n = 1_000_000
    path = tmp / "big.csv"
    t = np.arange(n) * 0.01
    with open(path, "w") as f:
        f.write("t,x\n")
        np.savetxt(f, np.c_[t, np.sin(t)], fmt="%.2f,%.6f")
    print("| formula | rows | horizon (steps) | wall (s) | CPU (s) | exit |")
    print("|---|---|---|---|---|---|")
    for formula, steps in (("G[0,1](x >= -2)", 100), ("G[0,1000](x >= -2)", 100_000)):
        code, wall, cpu, _ = _stepstl(["monitor", formula, str(path)])
        print(f"| `{formula}` | {n:.0e} | {steps} | {wall:.2f} | {cpu:.2f} | {code} |", flush=True)


def bench_memory(tmp: Path, max_steps: int) -> None:
    base = json.loads((ROOT / "examples" / "specs" / "reach_around_stove.json").read_text())
    print("| deadline (s) | window (steps at dt 0.02) | steps run | peak RSS (GB) | wall (s) | exit |")
    print("|---|---|---|---|---|---|")
    for by in (5, 60, 200):
        spec = json.loads(json.dumps(base))
        spec["subtasks"][0]["constraints"][0]["by"] = by
        path = tmp / f"reach_{by}.json"
        path.write_text(json.dumps(spec))
        out = tmp / f"run_{by}"
        code, wall, _, peak = _stepstl(["run-spec", str(path), "--out", str(out), "--no-video",
                                     "--quiet", "--max-steps", str(max_steps)])
        steps = sum(1 for _ in open(out / "history.jsonl")) if (out / "history.jsonl").exists() else 0
        print(f"| {by} | {int(by / 0.02)} | {steps} | {peak:.2f} | {wall:.0f} | {code} |", flush=True)


def bench_clauses(counts: list[int]) -> None:
    from stepstl.planner import PlanRequest, make_planner
    from stepstl.world import tabletop_scene

    planner, scene = make_planner("rules"), tabletop_scene()
    print("| clauses | planning time (s) | subtasks |")
    print("|---|---|---|")
    for n in counts:
        text = ", then ".join(["wait for 1 second"] * n)
        start = time.perf_counter()
        spec = planner.plan(PlanRequest(text, scene))
        print(f"| {n} | {time.perf_counter() - start:.2f} | {len(spec.subtasks)} |", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only", choices=("monitor", "memory", "clauses"))
    ap.add_argument("--max-steps", type=int, default=200)
    ap.add_argument("--clauses", type=int, nargs="+", default=[250, 500, 1000, 4000])
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="stepstl-bench-") as name:
        tmp = Path(name)
        if args.only in (None, "monitor"):
            bench_monitor(tmp)
        if args.only in (None, "memory"):
            bench_memory(tmp, args.max_steps)
        if args.only in (None, "clauses"):
            bench_clauses(args.clauses)


if __name__ == "__main__":
    main()
