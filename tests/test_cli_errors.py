"""The command line's failure shapes: one ``stepstl: error:`` line and status 2 for bad input,
status 3 and a bug-report request for an internal error, never a traceback; output that cannot
be encoded is escaped, not a crash."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from stepstl.cli import EXIT_INTERNAL
from tests.fuzzing import run_cli

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "examples" / "specs" / "reach_around_stove.json"


def test_out_below_a_file_is_one_clear_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    result = run_cli(["run-spec", str(SPEC), "--out", str(blocker / "sub" / "dir"), "--quiet"])
    assert result.code == 2
    assert result.err.count("\n") == 1
    assert "is a file, not a folder" in result.err and "Traceback" not in result.err


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes anywhere")
def test_out_in_an_unwritable_folder_is_one_clear_error(tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    result = run_cli(["run-spec", str(SPEC), "--out", str(locked / "run"), "--quiet"])
    assert result.code == 2 and "cannot create --out" in result.err


def test_sim_view_out_below_a_file_is_one_clear_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    result = run_cli(["sim", "view", "tabletop", "--out", str(blocker / "a.png")])
    assert result.code == 2 and result.err.startswith("stepstl: error: cannot create")


def test_internal_error_exits_3_with_a_report_request(monkeypatch, tmp_path):
    import stepstl.cli.spec as spec_cli

    def broken(*args, **kwargs):
        raise ZeroDivisionError("division by zero somewhere deep")

    monkeypatch.setattr(spec_cli, "_check", broken)
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))  # where the traceback is saved

    result = run_cli(["check", str(SPEC)])
    assert result.code == EXIT_INTERNAL
    assert result.err.startswith("stepstl: internal error: ZeroDivisionError: division by zero")
    assert "please report" in result.err and "Traceback" not in result.err
    saved = list(tmp_path.glob("stepstl-crash-*.txt"))
    assert len(saved) == 1 and "Traceback" in saved[0].read_text()


def test_ctrl_c_outside_the_loop_exits_130_without_a_traceback(monkeypatch):
    import stepstl.cli.spec as spec_cli

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(spec_cli, "_check", interrupted)
    result = run_cli(["check", str(SPEC)])
    assert result.code == 130
    assert result.err == "stepstl: interrupted\n"


def test_multi_line_messages_become_one_line(tmp_path):
    bad = json.loads(SPEC.read_text())
    bad["subtasks"][0]["params"]["point"] = [5, 5, 5]
    bad["subtasks"][0]["constraints"][0]["by"] = 1e9
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(bad))
    result = run_cli(["run-spec", str(path), "--out", str(tmp_path / "o"), "--quiet"])
    assert result.code == 2
    assert result.err.count("\n") == 1
    assert "outside the workspace" in result.err and "episode length" in result.err


def test_a_lone_surrogate_prints_escaped_in_a_real_process(tmp_path):
    # what a non-UTF-8 byte in an argument becomes under a UTF-8 locale
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src"), "PYTHONIOENCODING": "utf-8",
           "LC_ALL": "C.UTF-8"}
    proc = subprocess.run(
        [sys.executable, "-c", "import sys; from stepstl.cli import main; "
         "sys.exit(main(['plan', '--json', '--', 'put the red cube in the white bowl \\udcff']))"],
        capture_output=True, env=env, timeout=120)
    assert proc.returncode in (0, 1, 2), proc.stderr.decode(errors="replace")
    assert b"Traceback" not in proc.stderr and b"UnicodeEncodeError" not in proc.stderr
    assert b"\\udcff" in proc.stdout + proc.stderr


def test_report_text_with_a_lone_surrogate_is_drawn_and_written(tmp_path):
    pytest.importorskip("matplotlib")
    from stepstl.compiler import compile_plan
    from stepstl.runtime.report import plot_trajectory, write_html
    from stepstl.skills import default_catalog
    from stepstl.world import tabletop_scene

    from tests.runtime.test_report import synthetic_history

    spec = json.loads(SPEC.read_text())
    spec["instruction"] = "move \udcff there"
    spec["subtasks"][0]["description"] = "to \ud800 the point"
    plan = compile_plan(spec, default_catalog(), tabletop_scene())
    plot_trajectory(tmp_path / "t.png", plan, tabletop_scene(), synthetic_history())
    page = write_html(tmp_path / "index.html", plan, None, files={})
    text = page.read_text(encoding="utf-8")
    assert "move \\udcff there" in text and "to \\ud800 the point" in text
