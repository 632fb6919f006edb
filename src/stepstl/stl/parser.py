"""Parse STL text into the syntax tree of :mod:`stepstl.stl.ast`.

The grammar is package data (``stl.lark``). Accepted spellings: ``G``/``always``,
``F``/``eventually``, ``U``/``until``, ``&``/``&&``/``and``, ``|``/``||``/``or``,
``!``/``~``/``not``, ``->``/``=>``/``implies``, ``true``/``false``; intervals as ``[a,b]`` or
``[a:b]``, ``inf`` for an open end, and a missing interval meaning ``[0,inf]``.

Limits: operators nest at most :data:`MAX_NESTING` deep, and every number written must be a
finite float64 (``1e400`` is refused, never read as ``inf``: write ``inf`` for an open end).
Both are reported as :class:`~stepstl.errors.StlSyntaxError` at the offending token.
"""

from __future__ import annotations

import math
from functools import lru_cache
from importlib import resources

from lark import Lark, Token, Transformer, Tree, UnexpectedInput, v_args
from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedToken, VisitError

from stepstl.errors import FormulaError, StepError, StlSyntaxError
from stepstl.stl.ast import (
    TRUE, Always, And, Eventually, Formula, Implies, Not, Or, Predicate, Until, to_steps,
)

#: Deepest nesting of operators (not, and, or, implies, F, G, U) that parse() accepts. Every
#: semantics walks the tree recursively; 200 levels stay far from Python's recursion limit.
MAX_NESTING = 200

_OPERATORS = frozenset({"not_", "eventually", "always", "until", "and_", "or_", "implies"})

_FRIENDLY = {
    "IMPLIES": "'->'", "OR": "'|'", "AND": "'&'", "UNTIL": "'U'", "NOT": "'!'",
    "EVENTUALLY": "'F'", "ALWAYS": "'G'", "TRUE": "'true'", "FALSE": "'false'", "INF": "'inf'",
    "COMPARE": "a comparison (>=, <=, >, <)", "SIGN": "'+' or '-'", "SEP": "','",
    "LBRACK": "'['", "RSQB": "']'", "LPAR": "'('", "RPAR": "')'", "NAME": "a signal name",
    "NUMBER": "a number", "STAR": "'*'", "SLASH": "'/'", "$END": "the end of the formula",
}


@lru_cache(maxsize=1)
def _parser() -> Lark:
    grammar = resources.files("stepstl.stl").joinpath("stl.lark").read_text(encoding="utf-8")
    return Lark(grammar, parser="lalr", propagate_positions=False, maybe_placeholders=False)


def _expected(names: set[str] | frozenset[str]) -> str:
    shown = sorted({_FRIENDLY.get(n, n) for n in names})
    return ", ".join(shown[:8]) + (", ..." if len(shown) > 8 else "")


class _Build(Transformer):
    """Tree -> Formula. Raises :class:`StlSyntaxError` at the offending token."""

    def __init__(self, text: str, dt: float | None) -> None:
        super().__init__()
        self.text = text
        self.dt = dt

    def _error(self, token: Token, message: str, hint: str) -> StlSyntaxError:
        return StlSyntaxError(
            message, text=self.text, line=token.line or 1, column=token.column or 1, hint=hint
        )

    def _number(self, token: Token) -> float:
        value = float(token)
        if math.isinf(value):
            raise self._error(
                token,
                f"number {str(token)!r} is too large for a float64 (max about 1.8e308)",
                "use a smaller number (rescale the signal), or 'inf' for an open interval end",
            )
        return value

    # --- arithmetic ----------------------------------------------------------------------
    def var(self, items):
        return [(str(items[0]), 1.0)], 0.0

    def coef_var(self, items):
        return [(str(items[1]), self._number(items[0]))], 0.0

    def var_coef(self, items):
        return [(str(items[0]), self._number(items[1]))], 0.0

    def var_div(self, items):
        name, den = items
        value = self._number(den)
        if value == 0.0:
            raise self._error(den, "division by zero", "divide by a nonzero number")
        if math.isinf(1.0 / value):
            raise self._error(
                den, f"dividing by {str(den)!r} overflows float64", "divide by a larger number"
            )
        return [(str(name), 1.0 / value)], 0.0

    def const(self, items):
        return [], self._number(items[0])

    def sum(self, items):
        terms: dict[str, float] = {}
        offset = 0.0
        sign = 1.0
        for item in items:
            if isinstance(item, Token):  # SIGN
                sign = -1.0 if item == "-" else 1.0
                continue
            part, const = item
            for name, coef in part:
                terms[name] = terms.get(name, 0.0) + sign * coef
            offset += sign * const
            sign = 1.0
        return terms, offset

    @v_args(inline=True)
    def comparison(self, left, op: Token, right):
        (lterms, loff), (rterms, roff) = left, right
        terms = dict(lterms)
        for name, coef in rterms.items():
            terms[name] = terms.get(name, 0.0) - coef
        kept = tuple((n, c) for n, c in terms.items() if c != 0.0)
        if not kept:
            raise self._error(
                op,
                "comparison without a signal",
                "every predicate compares a signal (or a linear combination of signals) to a "
                "number, e.g. 'x >= 0.5' or 'x - y > 0'",
            )
        try:
            return Predicate(kept, str(op), roff - loff)
        except FormulaError as exc:  # coefficients or constants that overflow when combined
            raise self._error(op, "invalid predicate", str(exc)) from None

    # --- intervals -----------------------------------------------------------------------
    def bound(self, items):
        sign = -1.0 if len(items) == 2 and items[0] == "-" else 1.0
        token = items[-1]
        value = math.inf if token.type == "INF" else self._number(token)
        return sign * value, token

    def interval(self, items):
        bracket, (lo, _), _sep, (hi, _) = items
        try:
            return to_steps(lo, hi, self.dt, "this")
        except FormulaError as exc:
            raise self._error(
                bracket,
                "invalid interval",
                str(exc),
            ) from None

    # --- formulas ------------------------------------------------------------------------
    def true(self, _items):
        return TRUE

    def false(self, _items):
        return Not(TRUE)

    def not_(self, items):
        return Not(items[-1])

    def _unary(self, cls, items):
        arg = items[-1]
        lo, hi = items[1] if len(items) == 3 else (0, math.inf)
        return cls(arg, lo, hi)

    def eventually(self, items):
        return self._unary(Eventually, items)

    def always(self, items):
        return self._unary(Always, items)

    def until(self, items):
        left, right = items[0], items[-1]
        lo, hi = items[2] if len(items) == 4 else (0, math.inf)
        return Until(left, right, lo, hi)

    def and_(self, items):
        return And(tuple(i for i in items if isinstance(i, Formula)))

    def or_(self, items):
        return Or(tuple(i for i in items if isinstance(i, Formula)))

    def implies(self, items):
        return Implies(items[0], items[-1])


def parse(text: str, *, dt: float | None = None) -> Formula:
    """Parse STL text.

    Args:
        text: the formula, e.g. ``"G[0,2](x >= 0) & F[1,3](y - x > 0.5)"``.
        dt: sample period in seconds. When given, interval bounds are read as seconds and
            converted to steps (each bound must be a whole multiple of ``dt``); when None they
            are steps and must be whole numbers.

    Returns:
        The formula; ``parse(str(phi)) == phi`` for every formula ``phi``.

    Raises:
        StlSyntaxError: malformed text, with line, column, a caret excerpt and a hint.
    """
    if not isinstance(text, str):
        raise FormulaError(f"parse() expects STL text as a str, got {type(text).__name__}")
    if not text.strip():
        raise StlSyntaxError(
            "empty formula", text=text, line=1, column=1,
            hint="write a formula such as 'G[0,10](x >= 0)'",
        )
    try:
        tree = _parser().parse(text)
    except UnexpectedInput as exc:
        raise _syntax_error(text, exc) from None
    _check_nesting(text, tree)
    try:
        return _Build(text, dt).transform(tree)
    except VisitError as exc:
        if isinstance(exc.orig_exc, StepError):
            raise exc.orig_exc from None
        raise


def _check_nesting(text: str, tree: Tree) -> None:
    """Raise StlSyntaxError at the first operator nested deeper than MAX_NESTING (iterative)."""
    stack: list[tuple[Tree, int]] = [(tree, 0)]
    while stack:
        node, depth = stack.pop()
        if node.data in _OPERATORS:
            depth += 1
            if depth > MAX_NESTING:
                token = _first_token(node)
                raise StlSyntaxError(
                    f"the formula nests operators more than {MAX_NESTING} deep",
                    text=text, line=(token.line if token else None) or 1,
                    column=(token.column if token else None) or 1,
                    hint="split the formula, or merge chains such as '!!x > 0' and nested "
                    "'&' into one level",
                )
        stack.extend((c, depth) for c in node.children if isinstance(c, Tree))


def _first_token(tree: Tree) -> Token | None:
    stack: list[Tree | Token] = [tree]
    while stack:
        node = stack.pop()
        if isinstance(node, Token):
            return node
        stack.extend(reversed(node.children))
    return None


def _syntax_error(text: str, exc: UnexpectedInput) -> StlSyntaxError:
    line, column = exc.line or 1, exc.column or 1
    if isinstance(exc, UnexpectedEOF) or (
        isinstance(exc, UnexpectedToken) and exc.token.type == "$END"
    ):
        expected = getattr(exc, "expected", None) or getattr(exc, "accepts", set())
        lines = text.splitlines() or [""]
        line, column = len(lines), len(lines[-1]) + 1
        return StlSyntaxError(
            "the formula ends too early", text=text, line=line, column=column,
            hint=f"expected {_expected(expected)}; close every '(' and '[' and finish the "
            "last operand",
        )
    if isinstance(exc, UnexpectedCharacters):
        char = text[exc.pos_in_stream] if exc.pos_in_stream < len(text) else "?"
        hint = f"expected {_expected(exc.allowed)}" if exc.allowed else "remove it"
        if char == "=":
            hint = "comparisons are >=, <=, > and <; equality is not an STL predicate"
        return StlSyntaxError(
            f"unexpected character {char!r}", text=text, line=line, column=column, hint=hint
        )
    if isinstance(exc, UnexpectedToken):
        tok = exc.token
        hint = f"expected {_expected(exc.expected)}"
        if tok.type == "UNTIL":
            hint += "; 'U' is not associative, parenthesize one side: (a U[0,2] b) U[0,3] c"
        elif tok.type in ("EVENTUALLY", "ALWAYS", "UNTIL", "NOT", "TRUE", "FALSE", "INF"):
            hint += f"; {str(tok)!r} is a reserved word and cannot name a signal"
        return StlSyntaxError(
            f"unexpected {str(tok)!r}", text=text, line=line, column=column, hint=hint
        )
    return StlSyntaxError(str(exc), text=text, line=line, column=column, hint="check the syntax")
