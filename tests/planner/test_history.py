"""The recall history summarized for System 2, and the offline repair reading it."""

from __future__ import annotations

import math

import pytest

from stepstl.planner import PlanRequest, RecallContext
from stepstl.planner.history import summarize
from stepstl.planner.repair import SAFETY, repair
from stepstl.runtime.records import Event, EventKind, HistoryRecord

from .test_repair import LOCAL_SAFE, SCENE, feedback


def records(rho_hi, signal, *, label="1.safe_height", channel="safe_height", start=100):
    out = []
    for k, (hi, z) in enumerate(zip(rho_hi, signal)):
        events = (Event(EventKind.VIOLATION, start + k, 1, "fell below"),) if k == len(
            rho_hi) - 1 else ()
        out.append(HistoryRecord(
            step=start + k, time=(start + k) * 0.02, subtask=1, local_step=k, description="d",
            executor="mpc", observation={}, robot={}, signals={channel: z},
            robustness={label: (-math.inf, hi), "formula": (-math.inf, hi)}, events=events,
            invariants={"undisturbed.plate": 0.01 - 0.0005 * k}).to_dict())
    return tuple(out)


def test_summary_samples_robustness_and_finds_where_it_began_to_fall():
    hist = records([0.05, 0.06, 0.07, 0.07, 0.05, 0.03, 0.01, -0.004],
                   [0.05, 0.06, 0.07, 0.07, 0.05, 0.03, 0.01, -0.004])
    h = summarize(hist, samples=4)
    assert h.records == 8 and (h.first_step, h.last_step) == (100, 107)
    assert [s[0] for s in h.samples] == [100, 102, 105, 107]  # evenly spaced, the last kept
    assert h.falling_since["1.safe_height"] == 102  # the plateau 102-103 is part of the fall
    assert h.least_signal["safe_height"].value == pytest.approx(-0.004)
    assert h.least_signal["safe_height"].step == 107
    assert h.least_invariant["undisturbed.plate"].step == 107
    assert h.events == ((107, "violation", "fell below"),)
    text = h.text()
    assert "8 records, steps 100..107" in text and "1.safe_height at step 102" in text
    assert text.count('"robustness"') == 4
    assert summarize(()).text() == "(no history records)"


def test_rising_robustness_has_no_fall():
    h = summarize(records([0.01, 0.02, 0.03], [0.01, 0.02, 0.03]))
    assert h.falling_since == {}


def test_repair_raises_by_the_least_margin_in_the_history_and_says_so():
    fb = feedback(LOCAL_SAFE, 1, "safe_height", margin=-0.004, ee=(0.3, 0.15, 0.25),
                  held="blue_cube", step=107)
    channel = sorted(fb.constraint.formula.signals())[0]
    # the recall came late: the channel had been down to -1.2 cm two steps before
    hist = records([0.03, 0.01, -0.012, -0.008, -0.004], [0.03, 0.01, -0.012, -0.008, -0.004],
                   label=fb.label, channel=channel, start=103)
    ctx = RecallContext(previous=LOCAL_SAFE, completed=1, feedback=fb, history=hist)
    out = repair(PlanRequest(LOCAL_SAFE.instruction, SCENE, recall=ctx))
    (rev,) = out.revisions
    assert rev.new == pytest.approx(0.05 + 0.012 + SAFETY)
    assert "least margin in the history 0.012 m" in rev.reason
    assert f"least {channel} margin -0.012 m at step 105" in rev.reason
    assert "history of 5 records" in rev.reason
    # without a history the feedback's margin is all there is
    ctx = RecallContext(previous=LOCAL_SAFE, completed=1, feedback=fb)
    (rev,) = repair(PlanRequest(LOCAL_SAFE.instruction, SCENE, recall=ctx)).revisions
    assert rev.new == pytest.approx(0.05 + 0.004 + SAFETY) and "history" not in rev.reason


def test_a_retry_cites_where_the_robustness_began_to_fall():
    from .test_repair import SEED

    fb = feedback(SEED, 1, "avoid", margin=-0.03, ee=(0.3, 0.3, 0.2), held="red_cube",
                  step=104, signals={"avoid.stove": -0.03})
    hist = records([0.04, 0.05, 0.02, 0.0, -0.03], [0.04, 0.05, 0.02, 0.0, -0.03],
                   label=fb.label, channel="avoid.stove", start=100)
    ctx = RecallContext(previous=SEED, completed=1, feedback=fb, history=hist)
    out = repair(PlanRequest(SEED.instruction, SCENE, recall=ctx))
    assert all(f"robustness of {fb.label} began to fall at step 101 (2.02 s)" in r.reason
               for r in out.revisions)
