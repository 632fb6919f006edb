"""The whole pipeline as a user runs it: ``stepstl run "instruction"`` in the MuJoCo tabletop.

One instruction per constraint family (metric offset + timing window + avoidance, the seed's
own; a receptacle with not-before and deadline; hovering with a hold; waiting and going home;
a speed limit), each checked against the recorded history by an independent ground-truth test
written here (positions from the simulator's ground truth, not from the planner or from
perception: the runs perceive their scenes, the default, and the checks read the true start
poses and the true poses where things came to rest after the run, which the run's
perception.json records); and the
replanning case the issue asks for: the first attempt violates a safe-height constraint, the
formalizer repairs the clearance from the STL feedback, and the repaired plan succeeds.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

# through stepstl.sim._mujoco, which picks a headless GL backend before mujoco is imported
pytest.importorskip("stepstl.sim._mujoco")
pytest.importorskip("torch")

from stepstl.cli import main
from stepstl.runtime import read_history
from stepstl.world import tabletop_scene

DT = 0.02
SCENE = tabletop_scene()


class Records(list):
    """The history records, with the true poses at the start and the end of the run."""

    start: dict
    end: dict


def run(tmp_path, instruction: str, *extra: str, scene: str = "tabletop"):
    out = tmp_path / "report"
    code = main(["run", instruction, "--scene", scene, "--out", str(out), "--no-video",
                 "--quiet", *extra])
    history = Records(read_history(out / "history.jsonl"))
    perception = json.loads((out / "perception.json").read_text())
    assert perception["mode"] == "camera" and perception["camera"] == "front"
    history.start, history.end = perception["initial_truth"], perception["settled_truth"]
    spec = json.loads((out / "spec.json").read_text())
    return code, out, history, spec


def last(history, name: str) -> np.ndarray:
    """Where it truly came to rest after the run."""
    return np.asarray(history.end[name][:3])


def first(history, name: str) -> np.ndarray:
    """Where the scenario (randomized by the reset seed) truly put it."""
    return np.asarray(history.start[name][:3])


def xy_dist(a, b) -> float:
    return math.hypot(a[0] - b[0], a[1] - b[1])


def test_seed_instruction_in_window_left_of_the_mug_avoiding_the_stove(tmp_path, capsys):
    code, out, history, _ = run(
        tmp_path, "Within 5 to 8 seconds, put the red cube 8 cm left of the pink mug while "
                  "avoiding the stove")
    printed = capsys.readouterr().out
    assert code == 0, printed
    assert "F[250,400]((at_offset.red_cube.pink_mug >= 0)" in printed  # formulas are shown
    assert {p.name for p in out.iterdir()} >= {"history.jsonl", "index.html", "trajectory.png",
                                                "robustness.png", "spec.json"}
    # ground truth: the cube rests 8 cm left of the mug (2 cm tolerance), set down between 5
    # and 8 s, and neither the gripper nor the cube ever entered the stove's keep-out circle
    cube, mug = last(history, "red_cube"), last(history, "pink_mug")
    assert xy_dist(cube, (mug[0] - 0.08, mug[1])) < 0.02
    assert abs(cube[2] - 0.02) < 0.005
    released = next(r.time for r in history if r.subtask == 1 and r.robot["held"] is None)
    assert released <= 8.0 and history[-1].time >= 5.0
    # ("avoiding the stove" asks for no distance beyond the footprints: docs/semantics.md)
    stove = first(history, "stove")
    keep_out = SCENE.get("stove").geometry.radius
    cube_r = SCENE.get("red_cube").geometry.radius
    for r in history:
        assert xy_dist(r.robot["ee_position"], stove) > keep_out + SCENE.platform.ee_radius
        assert xy_dist(r.observation["red_cube"], stove) > keep_out + cube_r
    # the mug was not pushed
    assert xy_dist(mug, first(history, "pink_mug")) < 0.003


def test_receptacle_with_not_before_and_deadline(tmp_path):
    code, _, history, spec = run(
        tmp_path, "put the green cube in the tray no sooner than 4 seconds and no later than "
                  "10 seconds")
    assert code == 0
    kinds = [c["kind"] for c in spec["subtasks"][1]["constraints"]]
    assert sorted(kinds) == ["deadline", "not_before"]
    tray = SCENE.get("tray")
    cube = last(history, "green_cube")
    # inside the tray's walls, in the tray's own frame, and resting on its floor (not the rim)
    (hx, hy, hz), yaw = tray.geometry.size, history.end["tray"][3]
    dx, dy = np.subtract(cube[:2], last(history, "tray")[:2])
    along, across = dx * math.cos(yaw) + dy * math.sin(yaw), -dx * math.sin(yaw) + dy * math.cos(yaw)
    assert abs(along) < hx - 0.005 and abs(across) < hy - 0.005, (along, across)
    assert cube[2] < 2 * hz + 0.01  # below the rim
    done = next(e for r in history for e in r.events if e.kind.value == "completion"
                and e.subtask == 1)
    assert 4.0 <= done.step * DT <= 10.0
    assert xy_dist(last(history, "tray"), first(history, "tray")) < 0.003  # not knocked aside


def test_hover_and_hold(tmp_path):
    code, _, history, _ = run(tmp_path, "hover 10 cm above the pink mug for 2 seconds")
    assert code == 0
    mug = SCENE.get("pink_mug")
    at = first(history, "pink_mug")
    target = np.array([at[0], at[1], at[2] + mug.geometry.height / 2 + 0.10])
    near = [np.linalg.norm(np.asarray(r.robot["ee_position"]) - target) < 0.02 for r in history]
    # the longest run of samples within tolerance lasts the 2 s asked for
    best = run_len = 0
    for ok in near:
        run_len = run_len + 1 if ok else 0
        best = max(best, run_len)
    assert best * DT >= 2.0


def test_wait_then_go_home(tmp_path):
    code, _, history, spec = run(tmp_path, "pick up the green cube, wait 1 second, then go home")
    assert code == 0
    assert [s["skill"] for s in spec["subtasks"]] == ["pick", "wait", "go_home"]
    waiting = [r for r in history if r.subtask == 1]
    assert len(waiting) * DT >= 1.0
    assert max(np.linalg.norm(r.robot["ee_velocity"]) for r in waiting[5:]) < 0.02
    home = np.asarray(SCENE.platform.home)
    assert np.linalg.norm(np.asarray(history[-1].robot["ee_position"]) - home) < 0.02
    assert history[-1].robot["held"] == "green_cube"  # it was never put down


def test_speed_limit(tmp_path):
    code, _, history, spec = run(tmp_path, "slowly move the gripper 10 cm above the blue bowl")
    assert code == 0
    limit = spec["constraints"][0]["max_speed"] if spec["constraints"] else \
        spec["subtasks"][0]["constraints"][0]["max_speed"]
    assert limit == pytest.approx(0.1)
    assert max(np.linalg.norm(r.robot["ee_velocity"]) for r in history) <= limit
    bowl, at = SCENE.get("blue_bowl"), first(history, "blue_bowl")
    end = np.asarray(history[-1].robot["ee_position"])
    top = at[2] + bowl.geometry.height / 2
    assert xy_dist(end, at) < 0.02 and abs(end[2] - (top + 0.10)) < 0.02


def test_stack_three_cubes_in_the_named_order(tmp_path):
    code, _, history, spec = run(tmp_path, "stack red on green on blue", scene="stack3")
    assert code == 0
    assert [(s["skill"], s["params"].get("object")) for s in spec["subtasks"]] == [
        ("pick", "green_cube"), ("stack", "green_cube"), ("pick", "red_cube"),
        ("stack", "red_cube")]
    # ground truth: a standing tower, blue at the bottom where it started, each cube centred
    # within 1.5 cm on the one below and one cube height (4 cm) above it
    blue, green, red = (last(history, n) for n in ("blue_cube", "green_cube", "red_cube"))
    assert xy_dist(blue, first(history, "blue_cube")) < 0.005
    for low, high in ((blue, green), (green, red)):
        assert xy_dist(low, high) < 0.015
        assert abs(high[2] - low[2] - 0.04) < 0.006
    assert history[-1].robot["held"] is None


def test_safe_height_violation_is_repaired_from_stl_feedback(tmp_path, capsys):
    code, out, history, _ = run(
        tmp_path, "put the blue cube on the plate, keeping 5 cm above the other objects")
    printed = capsys.readouterr().out
    assert code == 0, printed
    events = [e for r in history for e in r.events]
    violation = next(e for e in events if e.kind.value == "violation")
    assert violation.data["label"].endswith("safe_height")
    assert violation.data["margin"] < 0  # the monitor saw the gripper inside the zone
    replan = next(e for e in events if e.kind.value == "replan")
    changes = {r["path"]: r for r in replan.data["revisions"]}
    raised = [r for p, r in changes.items() if p.endswith(".clearance")]
    assert raised and raised[0]["old"] == pytest.approx(0.05)
    # raised by exactly the violated margin plus the repair's safety amount
    assert raised[0]["new"] == pytest.approx(0.05 - violation.data["margin"] + 0.02, abs=1e-4)
    attempts = json.loads((out / "replans.json").read_text())
    assert attempts and all(a["error"] is None for a in attempts)
    assert "safe_height" in attempts[0]["feedback"]
    # one repair of the safe height is enough: a later recall may only come from another
    # clause (the kept placement, when the cube is dropped rather than set down and settles a
    # few mm off the target: issue 12's place fix is not on main yet)
    assert all("safe_height" not in a["feedback"] for a in attempts[1:])
    # ground truth: the cube ended on the plate, and after the repair the gripper kept the
    # raised clearance over every other object it passed
    plate = SCENE.get("plate")
    assert xy_dist(last(history, "blue_cube"), last(history, "plate")) < plate.geometry.radius
    new_clearance = raised[0]["new"]
    placing = [r for r in history if r.step > replan.step and r.description.startswith("put")]
    assert placing, "the repaired place subtask never ran"
    for r in placing:
        ee = np.asarray(r.robot["ee_position"])
        for name in ("pink_mug", "green_cube", "red_cube", "white_bowl", "blue_bowl"):
            ent = SCENE.get(name)
            beside = xy_dist(ee, r.observation[name]) - ent.geometry.radius - SCENE.platform.ee_radius
            over = ee[2] - (r.observation[name][2] + ent.geometry.height / 2) - new_clearance
            assert max(beside, over) >= 0, (r.step, name)
    # the task ended on the settled world, after the last subtask's completion
    assert history[-1].events[-1].kind.value == "settled"
    done = [e for r in history for e in r.events if e.kind.value == "completion"]
    assert done and done[-1].step <= history[-1].step
