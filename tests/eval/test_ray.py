"""Trials as Ray tasks on a local ``ray.init()`` (skipped when the ``ray`` extra is missing;
CI does not install it)."""

from __future__ import annotations

import pytest

from stepstl.eval.runner import RESULTS, read_results, run_trials, trial_plan
from stepstl.eval.tasks import builtin_tasks

ray = pytest.importorskip("ray")


def test_two_trials_run_as_ray_tasks_and_are_saved_and_skipped_on_rerun(tmp_path):
    import os

    from stepstl.eval.trial import TrialResult, TrialStatus

    def trial(task, arm, seed, out):  # a closure: Ray ships it by value
        return TrialResult(task=task.id, arm=arm, seed=seed, experiment=task.experiment,
                           group=task.group, status=TrialStatus.RAN, safe_success=True,
                           done=True, safe=True, cause=f"pid {os.getpid()}")

    plan = trial_plan(builtin_tasks("rq1")[:1], ["stl", "cost"], trials=1)
    results = run_trials(plan, tmp_path, progress=False, trial=trial, ray="local", workers=2)
    assert sorted(r.key for r in results) == sorted(k.key for k in plan)
    assert all(r.cause != f"pid {os.getpid()}" for r in results)  # ran in Ray workers
    assert len(read_results(tmp_path / RESULTS)) == 2
    again = run_trials(plan, tmp_path, progress=False, trial=trial, ray="local")
    assert sorted(r.key for r in again) == sorted(r.key for r in results)
