"""Ctrl-C / SIGTERM during ``stepstl run-spec`` (issue 16): the first signal stops the run at
the next step, flushes the history, writes the report for what ran (marked interrupted) and
exits 130; a second one exits 130 at once. Each test runs the CLI in a subprocess."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("stepstl.sim._mujoco")
pytest.importorskip("torch")

from stepstl.runtime import EventKind, read_history

ROOT = Path(__file__).resolve().parents[2]
CODE = "import sys; from stepstl.cli import main; sys.exit(main(sys.argv[1:]))"
#: waits far longer than the test: only a signal ends it
SPEC = {"instruction": "wait", "subtasks": [
    {"skill": "wait", "params": {"duration": "60 s"}, "description": "wait a minute"}]}


def start(tmp_path: Path) -> tuple[subprocess.Popen, Path]:
    spec = tmp_path / "spec.json"
    spec.write_text(json.dumps(SPEC))
    out = tmp_path / "report"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(ROOT / "src"), str(ROOT), os.environ.get("PYTHONPATH", "")]), MUJOCO_GL="egl")
    proc = subprocess.Popen(
        [sys.executable, "-c", CODE, "run-spec", str(spec), "--scene", "tabletop", "--out",
         str(out), "--no-video", "--quiet", "--max-steps", "100000"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    history = out / "history.jsonl"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if history.exists() and len(history.read_bytes().splitlines()) >= 5:
            return proc, out
        if proc.poll() is not None:
            raise AssertionError(f"the run ended early: {proc.communicate()}")
        time.sleep(0.05)
    proc.kill()
    raise AssertionError("the run did not start within 120 s")


def test_one_sigterm_stops_at_the_next_step_and_reports_what_ran(tmp_path):
    proc, out = start(tmp_path)
    os.kill(proc.pid, signal.SIGTERM)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, (stdout, stderr)
    assert "Traceback" not in stderr and "stopping at the next step" in stderr
    assert any(line.startswith("interrupted: ") for line in stdout.splitlines())
    records = read_history(out / "history.jsonl")
    assert [r.step for r in records] == list(range(len(records)))
    last = records[-1]
    assert [e.kind for e in last.events] == [EventKind.INTERRUPTED]
    page = (out / "index.html").read_text()
    assert "<b id='status'>interrupted</b>" in page and "id='interrupted'" in page
    assert (out / "robustness.png").exists()


def test_a_second_ctrl_c_exits_at_once(tmp_path):
    proc, out = start(tmp_path)
    os.kill(proc.pid, signal.SIGINT)
    time.sleep(0.05)
    os.kill(proc.pid, signal.SIGINT)
    t0 = time.monotonic()
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, (stdout, stderr)
    assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr
    assert time.monotonic() - t0 < 10
    assert not (out / "index.html").exists()  # it did not stay to write the report
    assert read_history(out / "history.jsonl")  # what was written is intact
