"""``stepstl monitor`` on traces as they arrive from elsewhere: spreadsheet byte-order marks,
UTF-16, stray bytes, deep JSON, no time column; and the offline path for long horizons."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.fuzzing import run_cli

FORMULA = "G[0,1](x >= 0)"


def wave_text(n=60):
    t = np.arange(n) * 0.05
    return "t,x\n" + "".join(f"{a:.2f},{np.cos(a):.4f}\n" for a in t)


def test_a_bom_does_not_flip_the_verdict(tmp_path):
    # regression: "\ufefft" hid the time column, so G[0,1] was read as 1 step, not 1 s
    plain, bom = tmp_path / "plain.csv", tmp_path / "bom.csv"
    text = wave_text()  # cos(t) >= 0 for t <= 1.57: G over 1 s holds from 0, 1 step as well
    text = text.replace("0.05,0.9988", "0.05,0.9988").replace("0.60,0.8253", "0.60,-0.1")
    plain.write_text(text)
    bom.write_bytes(b"\xef\xbb\xbf" + text.encode())
    a, b = run_cli(["monitor", FORMULA, str(plain)]), run_cli(["monitor", FORMULA, str(bom)])
    assert a.code == b.code == 1  # the dip at 0.6 s is inside the 1 s window
    assert a.out.replace(str(plain), "F") == b.out.replace(str(bom), "F")
    assert "horizon 20 steps = 1 s at dt 0.05 s" in b.out


@pytest.mark.parametrize("encoding", ["utf-16", "utf-8-sig", "utf-32"])
def test_other_marked_encodings_read_the_same(tmp_path, encoding):
    path = tmp_path / "t.csv"
    path.write_bytes(wave_text().encode(encoding))
    assert run_cli(["monitor", FORMULA, str(path)]).code == 0


@pytest.mark.parametrize("data, words", [
    (b"t,x\n0,1\n0.05,\xff\n", "is not UTF-8 text"),
    (wave_text().encode("utf-16-le"), "UTF-16 without a byte-order mark"),
])
def test_undecodable_traces_are_one_error(tmp_path, data, words):
    path = tmp_path / "t.csv"
    path.write_bytes(data)
    result = run_cli(["monitor", FORMULA, str(path)])
    assert result.code == 2 and result.err.count("\n") == 1 and words in result.err


def test_bounds_without_dt_are_refused_unless_steps_is_given(tmp_path):
    path = tmp_path / "x.csv"
    path.write_text("x\n" + "1\n" * 30)
    result = run_cli(["monitor", FORMULA, str(path)])
    assert result.code == 2
    assert "gives no sample period" in result.err and "--steps" in result.err
    assert run_cli(["monitor", FORMULA, str(path), "--steps"]).code == 0
    assert run_cli(["monitor", FORMULA, str(path), "--dt", "0.05"]).code == 0
    assert run_cli(["monitor", "x > 0", str(path)]).code == 0  # no bounds: nothing to mistake
    both = run_cli(["monitor", FORMULA, str(path), "--steps", "--dt", "0.1"])
    assert both.code == 2 and "contradict" in both.err


@pytest.mark.parametrize("dt", ["nan", "inf", "-1", "0"])
def test_a_bad_dt_is_one_error(tmp_path, dt):
    path = tmp_path / "x.csv"
    path.write_text("x\n1\n2\n")
    result = run_cli(["monitor", FORMULA, str(path), "--dt", dt])
    assert result.code == 2 and "--dt must be a positive number" in result.err


def test_deep_or_huge_json_traces_are_one_error(tmp_path):
    for name, text, words in [("deep.json", '{"x": ' + "[" * 3000 + "]" * 3000 + "}", "levels"),
                              ("big.json", '{"x": [' + "9" * 5000 + "]}", "digits")]:
        path = tmp_path / name
        path.write_text(text)
        result = run_cli(["monitor", "x > 0", str(path)])
        assert result.code == 2 and words in result.err and result.err.count("\n") == 1


def test_a_time_column_in_any_case_gives_dt(tmp_path):
    path = tmp_path / "t.json"
    path.write_text(json.dumps({"Time": [0, 0.1, 0.2], "x": [1, 1, 1]}))
    result = run_cli(["monitor", "G[0,0.2](x > 0)", str(path), "--json"])
    assert result.code == 0 and json.loads(result.out)["dt"] == 0.1


def test_step_verdicts_only_when_asked(tmp_path):
    path = tmp_path / "t.csv"
    path.write_text(wave_text())
    plain = json.loads(run_cli(["monitor", "G[0,0.5](x > 0)", str(path), "--json"]).out)
    online = json.loads(run_cli(["monitor", "G[0,0.5](x > 0)", str(path), "--json",
                                 "--online"]).out)
    assert plain["decided_at_step"] is None and online["decided_at_step"] == 10
    assert plain["robustness"] == online["robustness"]


def test_the_fast_csv_reader_agrees_with_the_careful_one():
    from stepstl.cli.monitor import _read_csv, _read_plain_csv

    text = "t, x ,y\n0,1.5,-2\n\n0.1, 2e-3 ,nan\n,,\n0.2,3,4\n"
    fast = _read_plain_csv(text)
    careful = _read_csv(text.replace("0,1.5", '0,"1.5"'), "f")  # quotes force the careful path
    assert fast is not None
    for (a, ta), (b, tb) in [(fast, careful)]:
        assert a.keys() == b.keys() == {"x", "y"}
        for k in a:
            np.testing.assert_array_equal(a[k], b[k])
        np.testing.assert_array_equal(ta, tb)
    assert _read_plain_csv("x,y\n1,2\n3\n") is None  # ragged: the careful reader says where
