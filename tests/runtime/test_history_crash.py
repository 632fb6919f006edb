"""The history file survives a run killed midway: every record written before the kill is
there and parses, in order; a line torn by the kill is skipped when reading."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

from stepstl.runtime import read_history

ROOT = Path(__file__).resolve().parents[2]

SCRIPT = textwrap.dedent("""
    import sys
    sys.path.insert(0, {root!r})
    from stepstl.compiler import compile_plan
    from stepstl.runtime import RunConfig, run
    from stepstl.skills import default_catalog
    from stepstl.world import tabletop_scene
    from tests.runtime.fakes import PointEnv, Straight

    spec = {{"instruction": "slowly", "subtasks": [
        {{"skill": "move_to", "params": {{"point": [0.25, 0.4, 0.2]}}, "description": "far",
          "constraints": [{{"kind": "deadline", "by": 60}}]}}]}}
    plan = compile_plan(spec, default_catalog(), tabletop_scene())
    # 1 mm/s: never arrives within the test; 5 ms per step
    run(plan, PointEnv(), {{"mpc": Straight((0.25, 0.4, 0.2), speed=0.001, sleep=0.005)}},
        config=RunConfig(history_path={path!r}, history_length=10, max_steps=100000))
""")


def test_history_survives_a_killed_run(tmp_path):
    path = tmp_path / "run.jsonl"
    script = tmp_path / "run.py"
    script.write_text(SCRIPT.format(root=str(ROOT), path=str(path)))
    proc = subprocess.Popen([sys.executable, str(script)], stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            if path.exists() and len(path.read_bytes().splitlines()) >= 40:
                break
            if proc.poll() is not None:
                raise AssertionError(f"the run ended early: {proc.stderr.read().decode()}")
            time.sleep(0.05)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    raw = path.read_text()
    records = read_history(path)
    assert len(records) >= 40
    assert [r.step for r in records] == list(range(len(records)))
    complete = [line for line in raw.splitlines() if line.endswith("}")]
    assert len(records) >= len(complete) - 1
    for line in complete[:-1]:
        json.loads(line)
    assert records[0].description == "far" and records[0].executor == "mpc"


def test_a_torn_last_line_is_skipped(tmp_path):
    from stepstl.runtime import HistoryLog
    from stepstl.runtime.records import HistoryRecord

    path = tmp_path / "h.jsonl"
    rec = HistoryRecord(step=0, time=0.0, subtask=0, local_step=0, description="d",
                        executor="mpc", observation={"cube": (0.0, 0.1, 0.02, 0.0)},
                        robot={"ee_position": [0, 0, 0], "ee_velocity": [0, 0, 0],
                               "gripper_width": 0.08, "held": None},
                        signals={"a": 1.0}, robustness={"0.goal": (float("-inf"), float("inf"))})
    with HistoryLog(3, path) as log:
        log.append(rec)
    with open(path, "a") as fh:
        fh.write('{"step": 1, "time": 0.0')  # the kill came mid-write
    assert read_history(path) == [rec]
