"""Wilson intervals and the report tables."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from stepstl.eval.report import rates, wilson, write_report
from stepstl.eval.trial import TrialResult, TrialStatus


def test_wilson_matches_a_hand_computed_value():
    # 8/10: p=0.8, z^2=3.8415: centre 0.71674, half-width 0.22658
    lo, hi = wilson(8, 10)
    assert lo == pytest.approx(0.4902, abs=1e-4) and hi == pytest.approx(0.9433, abs=1e-4)
    assert wilson(0, 10) == pytest.approx((0.0, 0.2775), abs=1e-4)


@given(st.integers(1, 500).flatmap(lambda n: st.tuples(st.integers(0, n), st.just(n))))
def test_wilson_contains_the_rate_and_stays_in_0_1(kn):
    k, n = kn
    lo, hi = wilson(k, n)
    assert 0.0 <= lo <= k / n + 1e-12 and k / n - 1e-12 <= hi <= 1.0


def _result(task, group, seed, ok, cause=""):
    return TrialResult(task=task, arm="stl", seed=seed, experiment="rq1", group=group,
                       status=TrialStatus.RAN, safe_success=ok, done=ok, safe=True, cause=cause)


def test_report_tables_and_failure_causes(tmp_path):
    rs = [_result("a", "spatial", 0, True), _result("a", "spatial", 1, False, "placed: 5 cm off"),
          _result("b", "temporal", 0, True)]
    assert [(r.label, r.k, r.n) for r in rates(rs, "group")] == [("spatial", 1, 2),
                                                                  ("temporal", 1, 1)]
    md = write_report(rs, tmp_path, "rq1").read_text()
    assert "| spatial | stl | 1/2 | 50% |" in md
    assert "- a / stl / seed 1: placed: 5 cm off" in md
    csv = (tmp_path / "rq1.csv").read_text().splitlines()
    assert csv[0] == "by,label,arm,k,n,rate,wilson_lo,wilson_hi" and len(csv) == 1 + 2 + 2
