"""Numbers and units in instructions: "8cm", "120 mm", "three inches", "2.5 in", "10 cm/s".

Everything is converted to SI units (m, s, m/s) here, once; the formalizer writes plain numbers
into the task spec. Number words ("eight", "twenty five", "one and a half") are read only when a
unit follows them, so "the two bowls" keeps its word.
"""

from __future__ import annotations

import re

#: Length units -> metres.
LENGTH_UNITS: dict[str, float] = {
    "mm": 0.001, "millimeter": 0.001, "millimeters": 0.001, "millimetre": 0.001,
    "millimetres": 0.001,
    "cm": 0.01, "centimeter": 0.01, "centimeters": 0.01, "centimetre": 0.01, "centimetres": 0.01,
    "m": 1.0, "meter": 1.0, "meters": 1.0, "metre": 1.0, "metres": 1.0,
    "in": 0.0254, "inch": 0.0254, "inches": 0.0254,
    "ft": 0.3048, "foot": 0.3048, "feet": 0.3048,
}
#: Time units -> seconds.
TIME_UNITS: dict[str, float] = {
    "s": 1.0, "sec": 1.0, "secs": 1.0, "second": 1.0, "seconds": 1.0,
    "ms": 0.001, "millisecond": 0.001, "milliseconds": 0.001,
    "min": 60.0, "mins": 60.0, "minute": 60.0, "minutes": 60.0,
    "h": 3600.0, "hr": 3600.0, "hrs": 3600.0, "hour": 3600.0, "hours": 3600.0,
}
#: Speed tokens (built by :func:`merge_speed_units`) -> m/s.
SPEED_UNITS: dict[str, float] = {f"{u}/s": v for u, v in LENGTH_UNITS.items()}

NUMBER_WORDS: dict[str, float] = {
    "zero": 0, "one": 1, "two": 2, "three": 3, "four": 4, "five": 5, "six": 6, "seven": 7,
    "eight": 8, "nine": 9, "ten": 10, "eleven": 11, "twelve": 12, "thirteen": 13,
    "fourteen": 14, "fifteen": 15, "sixteen": 16, "seventeen": 17, "eighteen": 18,
    "nineteen": 19, "twenty": 20, "thirty": 30, "forty": 40, "fifty": 50, "sixty": 60,
    "seventy": 70, "eighty": 80, "ninety": 90, "hundred": 100, "half": 0.5,
}
_TENS = {"twenty", "thirty", "forty", "fifty", "sixty", "seventy", "eighty", "ninety"}
_DIGITS = re.compile(r"^\d+(?:\.\d+)?$")
_PER = ("s", "sec", "second")

#: Unit words a number may be followed by (for number-word merging).
UNIT_WORDS = frozenset(LENGTH_UNITS) | frozenset(TIME_UNITS) | frozenset(SPEED_UNITS)


def is_number(word: str) -> bool:
    """True for a digit token such as ``"8"`` or ``"2.5"``."""
    return bool(_DIGITS.match(word))


def read_number_words(words: list[str], i: int) -> tuple[float, int] | None:
    """The value of the number words starting at ``words[i]`` and the index after them.

    Reads "eight", "twenty five", "twenty-five", "one and a half", "a hundred"; returns None
    when ``words[i]`` does not start a number.
    """
    j = i
    if j < len(words) and words[j] in ("a", "an") and j + 1 < len(words) and words[j + 1] in (
        "hundred", "half"
    ):
        j += 1
    if j >= len(words) or words[j] not in NUMBER_WORDS:
        return None
    if words[j] == "half" and j + 1 < len(words) and words[j + 1] in ("a", "an"):
        return 0.5, j + 2  # "half a minute"
    value = NUMBER_WORDS[words[j]]
    if words[j] == "hundred" and j > i:
        value = 100
    j += 1
    if words[j - 1] in _TENS:
        k = j + 1 if j < len(words) and words[j] == "-" else j
        if k < len(words) and words[k] in NUMBER_WORDS and NUMBER_WORDS[words[k]] < 10 \
                and words[k] != "half":
            value += NUMBER_WORDS[words[k]]
            j = k + 1
    if words[j:j + 3] == ["and", "a", "half"]:
        value += 0.5
        j += 3
    return float(value), j


def length(value: float, unit: str) -> float:
    """``value`` in ``unit`` (a key of :data:`LENGTH_UNITS`), in metres."""
    return value * LENGTH_UNITS[unit]


def duration(value: float, unit: str) -> float:
    """``value`` in ``unit`` (a key of :data:`TIME_UNITS`), in seconds."""
    return value * TIME_UNITS[unit]


def speed(value: float, unit: str) -> float:
    """``value`` in ``unit`` (a key of :data:`SPEED_UNITS`, e.g. ``"cm/s"``), in m/s."""
    return value * SPEED_UNITS[unit]


def per_second(words: list[str], i: int) -> int | None:
    """Index after a "/ s" or "per second" (or "a second") starting at ``words[i]``, else None."""
    if i + 1 < len(words) and words[i] in ("/", "per", "a") and words[i + 1] in _PER:
        return i + 2
    return None


def metres_text(x: float) -> str:
    """A length for descriptions: ``0.08`` -> ``"8 cm"``."""
    return f"{round(x * 100, 2):g} cm"


def seconds_text(x: float) -> str:
    """A duration for descriptions: ``2.0`` -> ``"2 s"``."""
    return f"{round(x, 3):g} s"


__all__ = [
    "LENGTH_UNITS", "NUMBER_WORDS", "SPEED_UNITS", "TIME_UNITS", "UNIT_WORDS", "duration",
    "is_number", "length", "metres_text", "per_second", "read_number_words", "seconds_text",
    "speed",
]
