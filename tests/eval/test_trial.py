"""The trial function's records and the ``stepstl eval`` command's input errors (no MPC run:
a full trial takes minutes and is measured in bench/, not here)."""

from __future__ import annotations

from dataclasses import replace

import pytest

from stepstl.cli import main
from stepstl.errors import EvalError
from stepstl.eval.tasks import builtin_tasks
from stepstl.eval.trial import TrialResult, TrialStatus, run_trial


def test_an_instruction_the_formalizer_rejects_is_a_recorded_failure(tmp_path):
    task = replace(builtin_tasks("rq1")[0], instruction="juggle the red cube")
    r = run_trial(task, "stl", 0, tmp_path / "t")
    assert r.status is TrialStatus.PLAN_FAILED and not r.safe_success
    assert r.cause.startswith("planner: ") and "juggle" in r.cause
    assert TrialResult.from_dict(r.to_dict()) == r


def test_an_unknown_arm_is_refused():
    with pytest.raises(EvalError, match=r"unknown arm 'gpt'; expected one of stl, stl-norecall"):
        run_trial(builtin_tasks("rq1")[0], "gpt", 0)


def test_cli_names_the_tasks_of_the_experiment(tmp_path, capsys):
    assert main(["eval", "rq1", "--tasks", "nope", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "no task(s) nope in experiment rq1; its tasks: rq1_logical_blue_in_blue_bowl" in err
    assert main(["eval", "suite", "--tasks", "rq1_spatial_left_of_mug", "--out",
                 str(tmp_path)]) == 2
    assert "no task(s) rq1_spatial_left_of_mug in experiment suite; its tasks: suite_00_" in (
        capsys.readouterr().err)
    assert main(["eval", "rq3", "--arms", "gpt", "--out", str(tmp_path)]) == 2
    assert "unknown arm(s) gpt; expected some of stl, stl-norecall, cost, cost-norecall" in (
        capsys.readouterr().err)
