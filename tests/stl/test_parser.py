import math

import pytest
from hypothesis import given

from stepstl.errors import FormulaError, StlSyntaxError
from stepstl.stl import (
    TRUE, Always, And, Eventually, F, G, Implies, Not, Or, Predicate, U, Until, horizon, parse,
    signal,
)
from tests.stl.strategies import formulas

x, y = signal("x"), signal("y")


@given(formulas())
def test_print_parse_round_trip(phi):
    assert parse(str(phi)) == phi


@given(formulas())
def test_printing_is_canonical(phi):
    assert str(parse(str(phi))) == str(phi)


@pytest.mark.parametrize(
    "text, expected",
    [
        ("G[0,10](x > 0)", Always(x > 0, 0, 10)),
        ("always[0:10] (x > 0)", Always(x > 0, 0, 10)),
        ("F[2,5] x >= 1", Eventually(x >= 1, 2, 5)),
        ("eventually[2,5](x >= 1)", Eventually(x >= 1, 2, 5)),
        ("(x > 0) U[0,3] (y > 0)", Until(x > 0, y > 0, 0, 3)),
        ("x > 0 until[0,3] y > 0", Until(x > 0, y > 0, 0, 3)),
        ("x > 0 & y > 0 & x < 1", And((x > 0, y > 0, x < 1))),
        ("x > 0 and y > 0 && x < 1", And((x > 0, y > 0, x < 1))),
        ("(x > 0 & y > 0) & x < 1", And((And((x > 0, y > 0)), x < 1))),
        ("x > 0 | y > 0 or x < 1 || y < 1", Or((x > 0, y > 0, x < 1, y < 1))),
        ("!x > 0", Not(x > 0)),
        ("not (x > 0)", Not(x > 0)),
        ("~x > 0", Not(x > 0)),
        ("x > 0 -> y > 0", Implies(x > 0, y > 0)),
        ("x > 0 => y > 0", Implies(x > 0, y > 0)),
        ("x > 0 implies y > 0 -> x < 1", Implies(x > 0, Implies(y > 0, x < 1))),
        ("x > 0 | y > 0 & x < 1", Or((x > 0, And((y > 0, x < 1))))),
        ("G(x > 0)", Always(x > 0, 0, math.inf)),
        ("F[3,inf](x > 0)", Eventually(x > 0, 3, math.inf)),
        ("true", TRUE),
        ("false", Not(TRUE)),
        ("x - y >= 0.1", x - y >= 0.1),
        ("2*x + y/4 - 3 <= y", 2 * x - 0.75 * y <= 3),
        ("x*2 < -1e-3", Predicate((("x", 2.0),), "<", -0.001)),
        ("0.5 < x", Predicate((("x", -1.0),), "<", -0.5)),
        ("ee.pos.z >= 0.05", signal("ee.pos.z") >= 0.05),
        ("Fx > 0 & notx < 1", And((signal("Fx") > 0, signal("notx") < 1))),
        ("G[0,2](x >= 0)  # a comment", Always(x >= 0, 0, 2)),
    ],
)
def test_spellings(text, expected):
    assert parse(text) == expected


def test_issue_formulas_parse_with_their_horizons():
    assert horizon(parse("G[0,100]((x > -1) -> F[0,20](y > 0))")) == 120
    assert horizon(parse("G[0,200] F[0,10] (x > 0)")) == 210
    f6 = "G[0,50](((x > 0.5) & (y < 0.2)) -> F[5,15](G[0,5](y > -0.5) | ((x < 0) U[0,10] (y > 1))))"
    assert horizon(parse(f6)) == 75
    assert parse(str(parse(f6))) == parse(f6)


def test_seconds_with_dt():
    assert parse("G[0,2](x >= 0)", dt=0.05) == Always(x >= 0, 0, 40)
    assert parse("F[0.5,1.5](x > 0)", dt=0.1) == Eventually(x > 0, 5, 15)
    assert F(x > 0, 0.5, 1.5, dt=0.1) == Eventually(x > 0, 5, 15)
    assert U(x > 0, y > 0, 0, 1, dt=0.25) == Until(x > 0, y > 0, 0, 4)


def test_operators_build_formulas():
    phi = (x > 0) & (y > 0) & (x < 1)
    assert phi == And((x > 0, y > 0, x < 1))
    assert (x > 0) | (y > 0) == Or((x > 0, y > 0))
    assert ~(x > 0) == Not(x > 0)
    assert (x > 0) >> (y > 0) == Implies(x > 0, y > 0)
    assert G(x > 0, 0, 5) == Always(x > 0, 0, 5)
    assert horizon(G(F(x > 0, 0, 3), 2, 5) & U(x > 0, y > 0, 1, 4)) == 8


@pytest.mark.parametrize(
    "text, message, hint",
    [
        ("G[0,2](x >= ", "ends too early at line 1, column 13", "a signal name"),
        ("G[2,1](x > 0)", "invalid interval at line 1, column 2", r"\[2, 1\] is unordered"),
        ("G[-1,2](x > 0)", "invalid interval", "negative bound"),
        ("F[0,0.5](x > 0)", "invalid interval", "not in whole steps"),
        ("x = 1", "unexpected character '='", "equality is not an STL predicate"),
        ("x > 0)", "unexpected '\\)' at line 1, column 6", "the end of the formula"),
        ("(x > 0", "ends too early", r"expected '\)'"),
        ("G[0,1](F > 0)", r"unexpected '>'", "'F'"),
        ("x > 0 U y > 0 U x < 1", "unexpected 'U'", "not associative"),
        ("x - x > 1", "comparison without a signal", "compares a signal"),
        ("a & b > 0", "unexpected '&'", "comparison"),
        ("", "empty formula", "G\\[0,10\\]"),
        ("x > 0 &\n  y >> 1", "line 2, column 6", "expected"),
    ],
)
def test_syntax_errors_point_at_the_problem(text, message, hint):
    with pytest.raises(StlSyntaxError, match=message) as info:
        parse(text)
    assert "^" in info.value.excerpt
    assert info.value.hint
    with pytest.raises(StlSyntaxError, match=hint):
        parse(text)


def test_syntax_error_fields():
    with pytest.raises(StlSyntaxError) as info:
        parse("G[0,2](x >= 0) &\n   (y ! 1)")
    err = info.value
    assert (err.line, err.column) == (2, 7)
    assert err.excerpt.splitlines() == ["       (y ! 1)", "          ^"]
    assert isinstance(err, ValueError)


def test_dt_that_does_not_divide_an_interval():
    with pytest.raises(StlSyntaxError, match=r"0.15 s is not a whole number of steps of dt = 0.1"):
        parse("G[0,0.15](x > 0)", dt=0.1)
    with pytest.raises(FormulaError, match="not a whole number of steps"):
        G(x > 0, 0, 0.15, dt=0.1)
    with pytest.raises(FormulaError, match="dt must be a positive number"):
        G(x > 0, 0, 1, dt=0)


@pytest.mark.parametrize(
    "build, message",
    [
        (lambda: Always(x > 0, 3, 1), r"interval \[3, 1\] is unordered"),
        (lambda: Eventually(x > 0, -1, 2), "negative bound"),
        (lambda: Always(x > 0, 0, 2.5), "not in whole steps"),
        (lambda: Always(x > 0, math.inf, math.inf), "start must be finite"),
        (lambda: Predicate((), ">=", 0.0), "has no signal"),
        (lambda: Predicate((("x", 1.0),), "==", 0.0), "must be one of"),
        (lambda: Predicate((("x", 1.0), ("x", 2.0)), ">=", 0.0), "appears twice"),
        (lambda: Predicate((("x", 0.0),), ">=", 0.0), "finite and nonzero"),
        (lambda: Predicate((("x", 1.0),), ">=", float("nan")), "got NaN"),
        (lambda: Predicate((("x", 1.0),), ">=", math.inf), "must be finite"),
        (lambda: And((x > 0,)), "at least two operands"),
        (lambda: (x > 0) & 3, "expects an STL formula on both sides"),
        (lambda: Not("x > 0"), "expects an STL formula"),
        (lambda: signal(""), "non-empty string"),
        (lambda: x * 0 > 1, "removes it"),
    ],
)
def test_invalid_nodes(build, message):
    with pytest.raises(FormulaError, match=message):
        build()


def test_parse_rejects_non_text():
    with pytest.raises(FormulaError, match="expects STL text as a str"):
        parse(b"x > 0")
