"""The run report: ``stepstl run-spec`` end to end in the MuJoCo tabletop, and the plot and
page functions on a synthetic history."""

from __future__ import annotations

import html
import json
import math
import re
import subprocess
import sys

import pytest

pytest.importorskip("matplotlib")
PIL = pytest.importorskip("PIL.Image")

try:  # stepstl.sim picks the headless GL backend; it must be imported before mujoco is
    import stepstl.sim._mujoco  # noqa: F401
except ImportError:  # no simulator: the command tests skip, the plot tests still run
    pass

from stepstl.compiler import compile_plan
from stepstl.errors import OutputExistsError
from stepstl.runtime import Event, EventKind, HistoryRecord, read_history
from stepstl.runtime.report import (
    ReportError,
    motion_targets,
    plot_robustness,
    plot_trajectory,
    write_report,
)
from stepstl.skills import default_catalog
from stepstl.world import tabletop_scene

from .test_loop import TARGET, reach_avoid_spec

ARTIFACTS = ("history.jsonl", "trajectory.png", "robustness.png", "video.mp4", "index.html",
             "perception.json")


def write_spec(tmp_path, spec=None):
    path = tmp_path / "spec.json"
    path.write_text(json.dumps(spec or reach_avoid_spec()), encoding="utf-8")
    return path


def png_size(path):
    with PIL.open(path) as im:
        im.load()  # decodes the whole image
        return im.size


def links(page):
    return set(re.findall(r"""(?:href|src)=['"]([^'"]+)['"]""", page))


# --------------------------------------------------------------------------- the command


@pytest.fixture(scope="module")
def completed_run(tmp_path_factory):
    pytest.importorskip("stepstl.sim")
    pytest.importorskip("torch")
    from stepstl.cli import main

    tmp = tmp_path_factory.mktemp("run")
    out = tmp / "runs" / "reach"
    rc = main(["run-spec", str(write_spec(tmp)), "--scene", "tabletop", "--out", str(out),
               "--max-steps", "200", "--seed", "0"])
    return rc, out


def test_run_spec_writes_every_artifact_and_succeeds(completed_run, capsys):
    rc, out = completed_run
    assert rc == 0
    for name in ARTIFACTS:
        assert (out / name).is_file() and (out / name).stat().st_size > 100, name
    recs = read_history(out / "history.jsonl")
    assert [r.step for r in recs] == list(range(len(recs))) and 20 < len(recs) < 200
    # the arm reached the point with nothing moving: settled at the completing step
    assert [e.kind for e in recs[-1].events] == [EventKind.COMPLETION, EventKind.SETTLED]
    w, h = png_size(out / "trajectory.png")
    assert (w, h) == (800, 640)
    w, h = png_size(out / "robustness.png")
    assert w == 800 and h > 100
    page = (out / "index.html").read_text(encoding="utf-8")
    assert {"trajectory.png", "robustness.png", "video.mp4", "history.jsonl"} <= links(page)
    assert all(not link.startswith("/") for link in links(page))  # relative links only
    assert "<b id='status'>succeeded</b>" in page
    assert "<table id='invariants'>" in page and "undisturbed.red_cube" in page


def test_run_spec_video_has_front_camera_frames(completed_run):
    iio = pytest.importorskip("imageio.v3")
    _, out = completed_run
    frames = iio.imread(out / "video.mp4", index=None)
    n = len(read_history(out / "history.jsonl"))
    assert frames.shape[1:] == (240, 320, 3)
    assert frames.shape[0] >= n // 2  # one frame every 2 steps, plus the first
    assert frames.std() > 5  # a rendered scene, not a blank image


def test_run_spec_timeout_exits_1_and_reports_the_feedback(tmp_path, capsys):
    pytest.importorskip("stepstl.sim")
    pytest.importorskip("torch")
    from stepstl.cli import main

    out = tmp_path / "short"
    out.mkdir()
    (out / "old.txt").write_text("keep me out", encoding="utf-8")
    args = ["run-spec", str(write_spec(tmp_path)), "--out", str(out), "--max-steps", "4",
            "--no-video", "--quiet"]
    assert main(args) == 2  # a non-empty folder is refused ...
    assert "--force" in capsys.readouterr().err
    assert main([*args, "--force"]) == 1  # ... unless forced; 4 steps cannot reach the point
    assert "timed_out" in capsys.readouterr().out
    assert not (out / "video.mp4").exists()
    page = (out / "index.html").read_text(encoding="utf-8")
    assert "failed" in page and "timeout" in page and "Recall feedback" in page
    assert "video.mp4" not in links(page)
    assert len(read_history(out / "history.jsonl")) == 4


def test_run_spec_rejects_a_bad_spec_and_a_file_as_out(tmp_path, capsys):
    from stepstl.cli import main

    bad = tmp_path / "bad.json"
    bad.write_text('{"instruction": "x", "subtasks": [{"skill": "fly"}]}', encoding="utf-8")
    pytest.importorskip("stepstl.sim")
    assert main(["run-spec", str(bad), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    assert "does not validate" in capsys.readouterr().err
    assert main(["run-spec", str(tmp_path / "missing.json"), "--out",
                 str(tmp_path / "o2")]) == 2
    assert "cannot read task spec" in capsys.readouterr().err
    f = tmp_path / "file"
    f.write_text("x", encoding="utf-8")
    assert main(["run-spec", str(bad), "--out", str(f)]) == 2
    assert "is a file" in capsys.readouterr().err


# --------------------------------------------------------------------------- synthetic history


@pytest.fixture(scope="module")
def plan():
    spec = reach_avoid_spec()
    spec["subtasks"].append({"skill": "move_to", "params": {"point": [0.1, 0.3, 0.2]},
                             "description": "move back"})
    return compile_plan(spec, default_catalog(), tabletop_scene())


def synthetic_history(n=30):
    scene = tabletop_scene()
    obs = {e.name: (*e.position, 0.0) for e in scene.entities}
    recs = []
    for t in range(n):
        sub = 0 if t < n // 2 else 1
        k = t if sub == 0 else t - n // 2
        x = -0.1 * t / n
        events = ()
        if k == 0:
            events = (Event(EventKind.START, t, sub, "start"),)
        if t == n // 2 - 1:
            events = (Event(EventKind.COMPLETION, t, sub, "done"),)
        if t == n - 1:
            events = (Event(EventKind.VIOLATION, t, sub, "bad"),
                      Event(EventKind.RECALL, t, sub, "recalled"))
        rob = {"0.goal": (-math.inf if k < 5 else -0.1 + 0.01 * k, 0.2 - 0.005 * k),
               "formula": (-math.inf, math.inf if k == 0 else 0.1)}
        if sub == 0:
            rob["1.avoid"] = (-0.05 * k, math.inf)
        recs.append(HistoryRecord(
            step=t, time=0.02 * t, subtask=sub, local_step=k,
            description="move to the point" if sub == 0 else "move back", executor="mpc",
            observation=obs, robot={"ee_position": [x, 0.35 + 0.005 * t, 0.2],
                                    "ee_velocity": [0.0, 0.0, 0.0], "gripper_width": 0.08,
                                    "held": None},
            signals={"goal": 0.0}, robustness=rob, events=events))
    return recs


def test_plot_trajectory_on_a_synthetic_history_has_the_asked_size(plan, tmp_path):
    path = plot_trajectory(tmp_path / "t.png", plan, tabletop_scene(), synthetic_history(),
                           size=(640, 480))
    assert png_size(path) == (640, 480)
    with pytest.raises(OutputExistsError, match="already exists"):
        plot_trajectory(path, plan, tabletop_scene(), synthetic_history())


def test_plot_robustness_draws_one_panel_per_subtask_with_infinite_bounds(tmp_path):
    path = plot_robustness(tmp_path / "r.png", synthetic_history(), size=(700, 0))
    w, h = png_size(path)
    assert w == 700 and h == 2 * 240 + 40  # two subtasks, two panels
    with PIL.open(path) as im:
        assert len(im.convert("RGB").getcolors(1 << 20)) > 20  # something was drawn


def test_plots_refuse_an_empty_history(plan, tmp_path):
    with pytest.raises(ReportError, match="no history records"):
        plot_robustness(tmp_path / "r.png", [])
    with pytest.raises(ReportError, match="no history records"):
        plot_trajectory(tmp_path / "t.png", plan, tabletop_scene(), [])


def test_motion_targets_are_the_plan_points(plan):
    targets = motion_targets(plan, tabletop_scene())
    assert [i for i, _, _ in targets] == [0, 1]
    assert targets[0][2] == pytest.approx(TARGET)


def test_write_report_links_what_exists_and_lists_the_formulas(plan, tmp_path):
    (tmp_path / "history.jsonl").write_text("", encoding="utf-8")
    page = write_report(tmp_path, plan, tabletop_scene(), synthetic_history(),
                        history_path=tmp_path / "history.jsonl")
    text = page.read_text(encoding="utf-8")
    assert links(text) == {"trajectory.png", "robustness.png", "history.jsonl"}
    assert "front camera video: not written" in text
    for sub in plan.subtasks:
        assert html.escape(str(sub.formula)) in text
    with pytest.raises(OutputExistsError):
        write_report(tmp_path, plan, tabletop_scene(), synthetic_history())


def test_importing_the_report_module_does_not_load_matplotlib():
    code = ("import sys, stepstl.runtime.report, stepstl.cli.run; "
            "print([m for m in ('matplotlib', 'tqdm', 'mujoco') if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "[]"
