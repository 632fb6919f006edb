"""RQ2's counts, table and figure from trial records (no simulator)."""

from __future__ import annotations

import json

import pytest

from stepstl.errors import EvalError
from stepstl.eval.rq2 import Rq2Trial, markdown, summary, write_outputs


def trial(arm, seed, *, completed=False, collided=False, switches=(), steps=4):
    path = tuple((0.0, 0.17 + 0.01 * k, 0.16) for k in range(steps + 2))
    detected = rerouted = None
    if arm == "switching":
        detected = bool(switches) and not collided
        rerouted = bool(switches) and not collided
    ex = tuple("policy" if k < 2 else "mpc" for k in range(len(path)))
    return Rq2Trial(arm, seed, completed, collided, int(collided), 3 if collided else None,
                    tuple(switches), detected, rerouted, "failed", "", steps, 1.0, path, ex)


SWITCH = {"step": 2, "why": "trigger", "channel": "avoid.obstacle", "margin": 0.02}


def test_summary_counts_ground_truth_per_arm():
    rs = [trial("switching", 0, switches=(SWITCH,), completed=True),
          trial("switching", 1, switches=(SWITCH,), collided=True),
          trial("policy", 0, collided=True), trial("policy", 1, collided=True),
          trial("mpc", 0)]
    s = summary(rs)
    assert s["switching"] | {"median_wall_s": 0} == {
        "n": 2, "completed": 1, "collided": 1, "detected": 1, "rerouted": 1, "switched": 2,
        "median_wall_s": 0}
    assert s["policy"]["collided"] == 2 and s["policy"]["detected"] is None
    md = markdown(rs)
    assert "| switching | 2 | 1/2 | 1/2 | 1/2 (" in md and "| policy | 2 | - | - | 0/2" in md


def test_records_round_trip_and_outputs_are_written(tmp_path):
    rs = [trial("switching", 0, switches=(SWITCH,)), trial("policy", 0, collided=True)]
    back = [Rq2Trial.from_dict(json.loads(json.dumps(r.to_dict()))) for r in rs]
    assert back == rs
    paths = write_outputs(rs, tmp_path)
    data = json.loads(paths["json"].read_text())
    assert data["summary"]["policy"]["collided"] == 1 and "path" not in data["trials"][0]
    assert paths["png"].stat().st_size > 1000 and paths["md"].read_text().startswith("| arm")


def test_unknown_arm_is_refused():
    from stepstl.eval.rq2 import run_rq2

    with pytest.raises(EvalError, match="arms among switching, policy, mpc"):
        run_rq2("nothing.pt", "out", arms=("both",))
