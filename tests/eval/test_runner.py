"""Resumable trials: a rerun skips finished trials; a torn line is not a result."""

from __future__ import annotations

import json

import pytest

from stepstl.errors import EvalError
from stepstl.eval.runner import RESULTS, read_results, run_trials, trial_plan
from stepstl.eval.tasks import builtin_tasks
from stepstl.eval.trial import TrialResult, TrialStatus

CALLS: list[tuple[str, str, int]] = []


def fake_trial(task, arm, seed, out):
    CALLS.append((task.id, arm, seed))
    return TrialResult(task=task.id, arm=arm, seed=seed, experiment=task.experiment,
                       group=task.group, status=TrialStatus.RAN, safe_success=seed % 2 == 0,
                       done=True, safe=seed % 2 == 0, cause="" if seed % 2 == 0 else "odd")


def test_a_second_run_skips_finished_trials(tmp_path):
    tasks = builtin_tasks("rq1")[:2]
    plan = trial_plan(tasks, ["stl"], trials=3, seed=5)
    CALLS.clear()
    first = run_trials(plan, tmp_path, progress=False, trial=fake_trial)
    assert len(CALLS) == 6 and [r.key for r in first] == [k.key for k in plan]
    CALLS.clear()
    again = run_trials(plan, tmp_path, progress=False, trial=fake_trial)
    assert CALLS == [] and again == first
    bigger = trial_plan(tasks, ["stl"], trials=4, seed=5)
    run_trials(bigger, tmp_path, progress=False, trial=fake_trial)
    assert sorted(CALLS) == sorted([(tasks[0].id, "stl", 8), (tasks[1].id, "stl", 8)])


def test_a_torn_last_line_is_rerun(tmp_path):
    tasks = builtin_tasks("rq1")[:1]
    plan = trial_plan(tasks, ["stl"], trials=2)
    run_trials(plan, tmp_path, progress=False, trial=fake_trial)
    path = tmp_path / RESULTS
    lines = path.read_text().splitlines()
    path.write_text(lines[0] + "\n" + lines[1][: len(lines[1]) // 2])  # killed mid-write
    assert [r.seed for r in read_results(path)] == [0]
    CALLS.clear()
    run_trials(plan, tmp_path, progress=False, trial=fake_trial)
    assert CALLS == [(tasks[0].id, "stl", 1)]
    assert json.loads(path.read_text().splitlines()[-1])["seed"] == 1


def test_a_process_pool_runs_the_same_trials(tmp_path):
    plan = trial_plan(builtin_tasks("rq1")[:1], ["stl", "stl-norecall"], trials=2)
    results = run_trials(plan, tmp_path, workers=2, progress=False, trial=fake_trial)
    assert sorted(r.key for r in results) == sorted(k.key for k in plan)
    assert len(read_results(tmp_path / RESULTS)) == 4


def test_bad_arm_and_trials_are_refused():
    with pytest.raises(EvalError, match=r"unknown arm\(s\) vlm; expected some of stl"):
        trial_plan(builtin_tasks("rq1"), ["vlm"], 1)
    with pytest.raises(EvalError, match=r"--trials must be >= 1, got 0"):
        trial_plan(builtin_tasks("rq1"), ["stl"], 0)
