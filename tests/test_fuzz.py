"""Bounded, seeded fuzzing of every input stepstl reads (the large run is bench/fuzz.py).

Each case must end with exit status 0, 1 or 2, a one-line ``stepstl: error:`` for 2 (a formula
syntax error may add its caret excerpt), no traceback, no API key in any output, no absurd
value accepted and no result changed by the encoding alone; see tests/fuzzing.py.
"""

from __future__ import annotations

import random

import pytest

from tests import fuzzing


def _check(cases, tmp_path):
    failures = []
    tried = 0
    for case, argv, ref in cases:
        tried += 1
        result = fuzzing.run_cli(argv)
        reference = None
        if ref is not None:
            target = argv[2] if argv[0] == "monitor" else (
                argv[argv.index("--scene") + 1] if "--scene" in argv else argv[1])
            ref_result = fuzzing.run_cli([str(ref) if a == target else a for a in argv])
            reference = fuzzing.Result(ref_result.code, ref_result.out.replace(str(ref), target),
                                       ref_result.err)
        verdict, why = fuzzing.judge(case, result, reference)
        if verdict != "clean":
            failures.append(f"{verdict}: {case.what}: {why}: exit {result.code}: "
                            f"{(result.err or result.out)[:200]}")
    assert tried > 0
    assert not failures, "\n".join(failures[:10])


def test_mutated_specs(tmp_path):
    _check(fuzzing.spec_cases(random.Random(16), 80, tmp_path), tmp_path)


def test_mutated_scene_files(tmp_path):
    _check(fuzzing.scene_cases(random.Random(16), 25, tmp_path), tmp_path)


def test_mutated_instructions(tmp_path):
    _check(fuzzing.instruction_cases(random.Random(16), 15), tmp_path)


def test_mutated_traces(tmp_path):
    _check(fuzzing.trace_cases(random.Random(16), 60, tmp_path), tmp_path)


def test_hostile_llm_replies(tmp_path):
    from tests.planner.chat_server import ChatServer

    failures = []
    with ChatServer() as server:
        for i, (case, content) in enumerate(fuzzing.reply_bodies(random.Random(16), 12)):
            verdict, why = fuzzing.judge(case, fuzzing.run_llm_case(server, content, tmp_path, i))
            if verdict != "clean":
                failures.append(f"{verdict}: {case.what}: {why}")
    assert not failures, "\n".join(failures)


@pytest.mark.parametrize("argv", [
    ["check", "examples/specs/red_cube_left_of_mug.json", "--scene", "/no/such/scene.yaml"],
    ["monitor", "G[0,1](x > 0", "examples/traces/wave.csv"],
    ["plan", "--", "put the \ud800 cube in the bowl"],
])
def test_the_judge_accepts_the_clean_error_shapes(argv):
    result = fuzzing.run_cli(argv)
    assert result.code == 2
    assert fuzzing.problems(result) == []


def test_the_judge_catches_what_it_should():
    assert fuzzing.problems(fuzzing.Result(3, "", "stepstl: internal error: x\n"))
    assert fuzzing.problems(fuzzing.Result(2, "", "stepstl: error: a\nb\n"))
    assert fuzzing.problems(fuzzing.Result(1, "Traceback (most recent call last):", ""))
    assert fuzzing.problems(fuzzing.Result(0, fuzzing.SECRET, ""))
    case = fuzzing.Case("spec", "x", absurd=True)
    assert fuzzing.judge(case, fuzzing.Result(0, "", ""))[0] == "silent"
    assert fuzzing.judge(case, fuzzing.Result(1, "", ""))[0] == "clean"
