"""The offline formalizer on its corpus: exact-match rates of the tuned and held-out splits, the
refusals, and planning time per instruction.

    python bench/formalizer_corpus.py               # all splits, 5 timed repeats
    python bench/formalizer_corpus.py --failures    # also list the held-out misses
    python bench/formalizer_corpus.py --json out.json

"Exact" follows tests/planner/corpus_spec.py: the same skills, entities and constraints on the
same subtasks, offsets within 5 mm, times to 1e-6 s; a must-refuse entry counts when it is
refused for the expected reason. An entry counts as *silently wrong* when the planner returns a
spec that does not match (or returns one for a must-refuse entry). The spec compared is the
parse result (``stepstl.planner.rules.draft``), so entries that use constraint kinds the catalog
does not define yet are scored on their structure.

Timing: ``time.perf_counter`` around ``draft(request)`` per instruction, after one untimed
warm-up pass over the corpus (it compiles each scene's patterns and loads lemminflect's tables);
the median of the repeats per instruction is reported, then the median, p95 and max over entries.
The issue-16 case (4000 repeated constraint phrases, 4000 clauses) is timed once each.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "tests" / "planner"))

import yaml
from corpus_spec import (
    differences,
    load,
    parse_expected,
    refusal_reason,
    refused_rightly,
    scenes,
)

from stepstl.errors import StepError
from stepstl.planner import PlanRequest
from stepstl.planner.rules import draft


def score(entries, scene_map, repeats: int) -> dict:
    rows = []
    for e in entries:
        exp = parse_expected(e.expected)
        request = PlanRequest(e.instruction, scene_map[e.scene])
        times = []
        outcome, detail = "", ""
        for _ in range(repeats):
            t0 = time.perf_counter()
            try:
                got = draft(request)
                err = None
            except StepError as exc:
                got, err = None, exc
            times.append(time.perf_counter() - t0)
        if err is not None:
            if exp.refusal is not None and refused_rightly(err, exp.refusal):
                outcome = "refused_right"
            elif exp.refusal is not None:
                outcome, detail = "refused_wrong_reason", refusal_reason(err)
            else:
                outcome, detail = "refused", f"{type(err).__name__}: {str(err)[:160]}"
        elif exp.refusal is not None:
            outcome, detail = "silently_wrong", f"accepted, expected a refusal ({exp.refusal})"
        else:
            diff = differences(got, exp)
            outcome, detail = ("exact", "") if not diff else ("silently_wrong", "; ".join(diff))
        rows.append({"id": e.id, "scene": e.scene, "instruction": e.instruction,
                     "outcome": outcome, "detail": detail,
                     "ms": statistics.median(times) * 1e3})
    n = len(rows)
    ok = sum(r["outcome"] in ("exact", "refused_right") for r in rows)
    must = [r for r in rows if parse_expected(next(
        x for x in entries if x.id == r["id"]).expected).refusal is not None]
    ms = [r["ms"] for r in rows]
    return {
        "n": n, "exact": ok, "rate": ok / n if n else 0.0,
        "silently_wrong": sum(r["outcome"] == "silently_wrong" for r in rows),
        "refused_but_plannable": sum(r["outcome"] == "refused" for r in rows),
        "must_refuse": len(must),
        "must_refuse_right": sum(r["outcome"] == "refused_right" for r in must),
        "median_ms": statistics.median(ms), "p95_ms": _p95(ms), "max_ms": max(ms),
        "rows": rows,
    }


def _p95(values: list[float]) -> float:
    """The 95th percentile (nearest rank)."""
    xs = sorted(values)
    return xs[max(0, min(len(xs) - 1, math.ceil(0.95 * len(xs)) - 1))]


def long_inputs(scene_map) -> list[tuple[str, float, str]]:
    sc = scene_map["tabletop"]
    cases = [
        ("4000 repeated constraint phrases",
         "Put the red cube in the tray" + ", avoiding the stove" * 4000 + "."),
        ("4000 clauses (put, then 3999 x go home)",
         "Put the red cube in the tray" + ", then go home" * 3999 + "."),
    ]
    out = []
    for name, text in cases:
        t0 = time.perf_counter()
        try:
            spec = draft(PlanRequest(text, sc))
            what = f"{len(spec['subtasks'])} subtasks, {len(spec['constraints'])} constraints"
        except StepError as exc:
            what = f"{type(exc).__name__}: {str(exc)[:80]}"
        out.append((name, time.perf_counter() - t0, what))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--failures", action="store_true", help="list the misses of both splits")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    scene_map = scenes()
    old = yaml.safe_load((ROOT / "tests/planner/instructions.yaml").read_text(encoding="utf-8"))
    tuned_texts = {c["instruction"] for c in old}
    tuned = load("tuned")
    tuned_texts |= {e.instruction for e in tuned}
    heldout_all = load("heldout")
    heldout = [e for e in heldout_all if e.instruction not in tuned_texts]
    dropped = [e.id for e in heldout_all if e.instruction in tuned_texts]
    heldout2_all = load("heldout2")
    seen = tuned_texts | {e.instruction for e in heldout_all}
    heldout2 = [e for e in heldout2_all if e.instruction not in seen]
    dropped += [e.id for e in heldout2_all if e.instruction in seen]
    heldout3_all = load("heldout3")
    seen |= {e.instruction for e in heldout2_all}
    heldout3 = [e for e in heldout3_all if e.instruction not in seen]
    dropped += [e.id for e in heldout3_all if e.instruction in seen]
    heldout4_all = load("heldout4")
    seen |= {e.instruction for e in heldout3_all}
    heldout4 = [e for e in heldout4_all if e.instruction not in seen]
    dropped += [e.id for e in heldout4_all if e.instruction in seen]
    t0 = time.perf_counter()
    draft(PlanRequest(tuned[0].instruction, scene_map[tuned[0].scene]))
    cold = time.perf_counter() - t0
    t0 = time.perf_counter()
    for e in tuned + heldout + heldout2 + heldout3 + heldout4:  # warm-up
        try:
            draft(PlanRequest(e.instruction, scene_map[e.scene]))
        except StepError:
            pass
    warm = time.perf_counter() - t0
    results = {"tuned": score(tuned, scene_map, args.repeats),
               "heldout": score(heldout, scene_map, args.repeats),
               "heldout2": score(heldout2, scene_map, args.repeats),
               "heldout3": score(heldout3, scene_map, args.repeats),
               "heldout4": score(heldout4, scene_map, args.repeats)}
    print(f"first instruction of the process (lemminflect tables, pattern compiles): "
          f"{cold * 1e3:.0f} ms; warm-up pass over {len(tuned) + len(heldout) + len(heldout2) + len(heldout3) + len(heldout4)} instructions: "
          f"{warm:.2f} s")
    total = (len(old) + len(tuned) + len(heldout_all) + len(heldout2_all) + len(heldout3_all)
             + len(heldout4_all))
    held = len(heldout_all) + len(heldout2_all) + len(heldout3_all) + len(heldout4_all)
    print(f"corpus: {total} instructions ({len(old)} instructions.yaml + {len(tuned)} tuned, "
          f"{held} held out = {100 * held / total:.0f} %)")
    if dropped:
        print(f"held-out entries repeating a tuned instruction, not scored: {', '.join(dropped)}")
    print()
    print("| split | entries | exact | rate | silently wrong | refused but plannable "
          "| must-refuse right | median ms | p95 ms | max ms |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name, r in results.items():
        print(f"| {name} | {r['n']} | {r['exact']} | {100 * r['rate']:.1f} % "
              f"| {r['silently_wrong']} | {r['refused_but_plannable']} "
              f"| {r['must_refuse_right']} / {r['must_refuse']} | {r['median_ms']:.1f} "
              f"| {r['p95_ms']:.1f} | {r['max_ms']:.1f} |")
    print()
    print("| long input | seconds | result |")
    print("|---|---|---|")
    for name, secs, what in long_inputs(scene_map):
        print(f"| {name} | {secs:.2f} | {what} |")
    if args.failures:
        for name, r in results.items():
            print(f"\n{name} misses:")
            for row in r["rows"]:
                if row["outcome"] not in ("exact", "refused_right"):
                    print(f"  {row['id']} [{row['outcome']}] {row['instruction']}\n"
                          f"      {row['detail'][:300]}")
    if args.json:
        args.json.write_text(json.dumps(results, indent=1), encoding="utf-8")


if __name__ == "__main__":
    main()
