import json

import numpy as np
import pytest

from stepstl.cli import main


@pytest.fixture
def wave(tmp_path):
    t = np.arange(60) * 0.05
    path = tmp_path / "wave.csv"
    rows = ["t,x,y"] + [f"{a:.2f},{np.sin(a):.4f},{np.cos(a):.4f}" for a in t]
    path.write_text("\n".join(rows) + "\n")
    return path


def test_monitor_reports_robustness_verdict_and_violations(wave, capsys):
    code = main(["monitor", "G[0,1](x >= 0)", str(wave), "--dt", "0.05"])
    out = capsys.readouterr().out
    assert code == 1  # x(0) = sin(0) = 0 exactly: on the boundary, so not satisfied
    assert "formula     G[0,20](x >= 0)" in out
    assert "robustness  0 at step 0" in out
    assert "verdict     pending" in out
    assert "violated at " in out


def test_monitor_json(wave, capsys):
    code = main(["monitor", "F[0,0.5](y < 0.9) & G[0,2](x > -1)", str(wave), "--json", "--online"])
    report = json.loads(capsys.readouterr().out)
    assert code == 0
    assert report["dt"] == 0.05  # taken from the time column
    assert report["formula"] == "F[0,10](y < 0.9) & G[0,40](x > -1)"
    assert report["verdict"] == "satisfied"
    y = np.cos(np.arange(60) * 0.05)
    assert report["robustness"] == pytest.approx(min(0.9 - np.round(y[:11], 4).min(), 1.0), abs=1e-9)
    # satisfied needs the whole G[0,40] window: decided online at the last step of it
    assert report["decided_at_step"] == 40


def test_violated_steps_are_grouped(tmp_path, capsys):
    path = tmp_path / "trace.json"
    path.write_text(json.dumps({"x": [1, 1, -1, -1, 1, -1, 1]}))
    code = main(["monitor", "x > 0", str(path), "--json"])
    report = json.loads(capsys.readouterr().out)
    assert code == 0
    assert report["violated_steps"] == [[2, 3], [5, 5]]
    main(["monitor", "x > 0", str(path), "--dt", "0.5"])
    assert "violated at 2-3 (1-1.5 s), 5 (2.5 s)" in capsys.readouterr().out


@pytest.mark.parametrize(
    "content, args, message",
    [
        ("x,y\n1,2\n3\n", [], "line 3: 1 values for 2 columns"),
        ("x,y\n1,a\n", [], "column 'y': 'a' is not a number"),
        ("t,x\n0,1\n0.1,2\n0.3,3\n", [], "not uniformly sampled"),
        ("x\n1\n2\n", ["--t", "5"], "outside the trace"),
        ("x\n1\n", [], "reads signal\\(s\\) 'z'"),
    ],
)
def test_bad_input_gives_one_clear_error(tmp_path, capsys, content, args, message):
    path = tmp_path / "bad.csv"
    path.write_text(content)
    formula = "G[0,1](z > 0)" if "'z'" in message else "x > 0"
    assert main(["monitor", formula, str(path), *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("stepstl: error: ")
    assert err.count("\n") <= 4
    import re

    assert re.search(message, err)


def test_missing_file(capsys):
    assert main(["monitor", "x > 0", "no/such/file.csv"]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_syntax_error_has_caret(tmp_path, capsys):
    path = tmp_path / "t.csv"
    path.write_text("x\n1\n")
    assert main(["monitor", "G[0,1](x >= ", str(path)]) == 2
    err = capsys.readouterr().err
    assert "^" in err and "hint:" in err
