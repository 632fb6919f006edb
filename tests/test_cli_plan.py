"""``stepstl plan``: the spec, the validation result and the formulas, and its exit codes."""

from __future__ import annotations

import json

from stepstl.cli import main

SEED = ("Within 5 to 8 seconds, put the red cube 8 cm left of the pink mug while avoiding the "
        "stove")


def test_plan_prints_spec_validation_and_formulas(capsys) -> None:
    assert main(["plan", SEED]) == 0
    out = capsys.readouterr().out
    spec_text = out[: out.index("validation:")]
    spec = json.loads(spec_text)
    assert spec["instruction"] == SEED
    assert [s["skill"] for s in spec["subtasks"]] == ["pick", "place"]
    assert "validation: ok" in out
    assert "[1] place (mpc): put the red cube 8 cm left of the pink mug" in out
    assert ("F[250,400]((at_offset.red_cube.pink_mug >= 0) & (set_down.red_cube >= 0) & "
            "(released.red_cube >= 0)) & G[0,249](holding.red_cube >= 0)") in out
    assert "G[0,400](avoid.stove >= 0)" in out
    # what the keep-out is made of: the footprints and the distance asked, nothing else
    assert ("avoid: throughout 0..8 s from task start: the tool point at least 0.112 m from "
            "stove's centre = its radius 0.050 + the gripper's footprint 0.062 + the distance "
            "asked 0 m") in out


def test_plan_json_is_one_object(capsys) -> None:
    assert main(["plan", "stack red on green on blue", "--scene", "tabletop", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["ok"] is True and data["issues"] == []
    assert [(s["skill"], s["params"].get("object")) for s in data["spec"]["subtasks"]] == [
        ("pick", "green_cube"), ("stack", "green_cube"), ("pick", "red_cube"),
        ("stack", "red_cube")]
    assert len(data["formulas"]) == 4 and "on_top_of.green_cube.blue_cube" in data["formulas"][1]


def test_plan_unknown_words_and_references_exit_2(capsys) -> None:
    assert main(["plan", "juggle the red cube"]) == 2
    err = capsys.readouterr().err
    assert "juggle" in err
    assert main(["plan", "put the purple cube in the tray", "--json"]) == 2
    data = json.loads(capsys.readouterr().out)
    assert data["ok"] is False and "purple cube" in data["error"] and "red_cube" in data["error"]


def test_plan_reports_consistency_issues_with_exit_1(capsys) -> None:
    # 0.2 s is too short to carry the cube to the bowl at the platform's top speed
    code = main(["plan", "within 0.2 seconds, put the red cube in the blue bowl", "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == 1 and data["ok"] is False
    assert {i["code"] for i in data["issues"]} == {"window_too_early"}


def test_run_refuses_an_inconsistent_plan_without_force(capsys, tmp_path) -> None:
    import pytest

    pytest.importorskip("stepstl.sim._mujoco")
    out = tmp_path / "report"
    code = main(["run", "within 0.2 seconds, put the red cube in the blue bowl", "--out",
                 str(out), "--no-video", "--quiet"])
    err = capsys.readouterr().err
    assert code == 1
    assert "window_too_early" in err and "nothing was executed" in err and "--force" in err
    assert not out.exists()


def test_run_with_force_executes_an_inconsistent_plan_and_says_so(capsys, tmp_path) -> None:
    import pytest

    pytest.importorskip("stepstl.sim._mujoco")
    pytest.importorskip("torch")
    out = tmp_path / "report"
    main(["run", "within 0.2 seconds, put the red cube in the blue bowl", "--out", str(out),
          "--no-video", "--quiet", "--force", "--max-steps", "2", "--max-recalls", "0"])
    err = capsys.readouterr().err
    assert "--force: executing the plan despite the consistency issues" in err
    assert (out / "history.jsonl").exists()
