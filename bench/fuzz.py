"""Mutation fuzzing of stepstl's inputs at scale: counts of clean / crash / silently accepted.

    PYTHONPATH=src nice python bench/fuzz.py                      # the bench/README.md sizes
    PYTHONPATH=src python bench/fuzz.py --specs 200 --scenes 50 --instructions 50 \\
        --traces 20 --llm 20 --seed 1                             # a quick run

Every case runs the real command line in-process (``stepstl check``, ``plan``, ``monitor``) or
the LLM planner against the local chat server (tests/planner/chat_server.py); the mutators and
the verdicts are in tests/fuzzing.py (the test suite runs a small seeded sample of the same).
Prints one table row per input kind and, for every crash or silent acceptance, the case.
"""

from __future__ import annotations

import argparse
import os
import random
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("MUJOCO_GL", "egl")

from tests import fuzzing  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--specs", type=int, default=5000)
    ap.add_argument("--scenes", type=int, default=1000)
    ap.add_argument("--instructions", type=int, default=1000)
    ap.add_argument("--traces", type=int, default=100)
    ap.add_argument("--llm", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--show", type=int, default=20, help="failing cases printed per kind")
    args = ap.parse_args()

    rows = []
    with tempfile.TemporaryDirectory(prefix="stepstl-fuzz-") as tmp_name:
        tmp = Path(tmp_name)
        kinds = [
            ("specs", lambda rng: fuzzing.spec_cases(rng, args.specs, tmp)),
            ("scenes", lambda rng: fuzzing.scene_cases(rng, args.scenes, tmp)),
            ("instructions", lambda rng: fuzzing.instruction_cases(rng, args.instructions)),
            ("traces", lambda rng: fuzzing.trace_cases(rng, args.traces, tmp)),
        ]
        for name, cases in kinds:
            rows.append(_run(name, cases(random.Random(f"{args.seed}-{name}")), args.show, tmp))
        rows.append(_run_llm(args.llm, random.Random(f"{args.seed}-llm"), args.show, tmp))

    print()
    print("| input | tried | clean | crash | silently accepted | exit 0 / 1 / 2 | time |")
    print("|---|---|---|---|---|---|---|")
    for name, counts, codes, seconds in rows:
        print(f"| {name} | {sum(counts.values())} | {counts['clean']} | {counts['crash']} | "
              f"{counts['silent']} | {codes[0]} / {codes[1]} / {codes[2]} | {seconds:.0f} s |")
    bad = sum(c["crash"] + c["silent"] for _, c, _, _ in rows)
    return 1 if bad else 0


def _run(name, cases, show, tmp):
    counts, codes = Counter(), Counter()
    start = time.perf_counter()
    shown = 0
    references = {}
    for case, argv, ref in cases:
        result = fuzzing.run_cli(argv)
        reference = None
        if ref is not None:
            ref_argv = [str(ref) if a == argv_path(argv) else a for a in argv]
            key = tuple(ref_argv)
            if key not in references:
                references[key] = fuzzing.run_cli(ref_argv)
            ref_result = references[key]
            # the reference names its own file in its output; compare everything else
            reference = fuzzing.Result(ref_result.code,
                                       ref_result.out.replace(str(ref), argv_path(argv)),
                                       ref_result.err)
        verdict, why = fuzzing.judge(case, result, reference)
        counts[verdict] += 1
        codes[result.code] += 1
        if verdict != "clean" and shown < show:
            shown += 1
            print(f"[{name}] {verdict}: {case.what}\n    {'; '.join(why)}\n    exit {result.code}: "
                  f"{(result.err or result.out).strip()[:300]}")
    seconds = time.perf_counter() - start
    print(f"{name}: {dict(counts)} in {seconds:.0f} s", flush=True)
    return name, counts, codes, seconds


def argv_path(argv):
    """The mutated file in a command line (the argument the reference replaces)."""
    if argv[0] == "monitor":
        return argv[2]
    if "--scene" in argv:
        return argv[argv.index("--scene") + 1]
    return argv[1]


def _run_llm(count, rng, show, tmp):
    from tests.planner.chat_server import ChatServer

    counts, codes = Counter(), Counter()
    start = time.perf_counter()
    shown = 0
    with ChatServer() as server:
        for i, (case, content) in enumerate(fuzzing.reply_bodies(rng, count)):
            result = fuzzing.run_llm_case(server, content, tmp, i)
            verdict, why = fuzzing.judge(case, result)
            counts[verdict] += 1
            codes[result.code] += 1
            if verdict != "clean" and shown < show:
                shown += 1
                print(f"[llm] {verdict}: {case.what}\n    {'; '.join(why)}\n    exit "
                      f"{result.code}: {(result.err or result.out).strip()[:300]}")
    seconds = time.perf_counter() - start
    print(f"llm replies: {dict(counts)} in {seconds:.0f} s", flush=True)
    return "LLM replies", counts, codes, seconds


if __name__ == "__main__":
    sys.exit(main())
