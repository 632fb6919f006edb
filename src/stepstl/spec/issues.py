"""Validation and consistency issues: where, what, expected vs received, and what to do.

Messages are written to be pasted back into a planner's prompt; :func:`format_issues` renders
a list of them as that text.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Issue:
    """One problem in a task spec or compiled plan.

    Attributes:
        path: JSON path of the offending value, e.g. ``$.subtasks[1].params.offset``.
        code: stable rule identifier, e.g. ``unknown_entity``.
        message: what is wrong, one sentence.
        expected: what would be accepted.
        received: what was given (JSON text, or ``(missing)``).
        hint: what to do about it.
    """

    path: str
    code: str
    message: str
    expected: str
    received: str
    hint: str

    def __str__(self) -> str:
        return (
            f"{self.path}: {self.message} [{self.code}]\n"
            f"  expected: {self.expected}\n  received: {self.received}\n  hint: {self.hint}"
        )

    def to_dict(self) -> dict[str, str]:
        return {
            "path": self.path, "code": self.code, "message": self.message,
            "expected": self.expected, "received": self.received, "hint": self.hint,
        }


def shown(value: Any) -> str:
    """Compact JSON-like text of a received value."""
    import json

    try:
        text = json.dumps(value, sort_keys=True)
    except (TypeError, ValueError, RecursionError):
        try:
            text = repr(value)
        except (ValueError, RecursionError):  # an int beyond Python's digit limit, deep nesting
            return f"<a {type(value).__name__} too large to show>"
    return text if len(text) <= _SHOWN_LIMIT else text[: _SHOWN_LIMIT - 3] + "..."


#: Longest received value an issue quotes (a 5000-digit number or a pasted essay is cut).
_SHOWN_LIMIT = 200


def format_issues(issues: Sequence[Issue]) -> str:
    """All issues as one block of text for a repair prompt (or ``ok``)."""
    if not issues:
        return "ok"
    head = f"{len(issues)} issue{'s' if len(issues) != 1 else ''} found; fix all of them:"
    return "\n".join([head] + [f"{i + 1}. {issue}" for i, issue in enumerate(issues)])
