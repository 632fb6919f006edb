"""Reading text and structured data from outside: encodings, nesting depth, number sizes.

Every file or reply stepstl reads (task specs, scenes, traces, LLM replies) goes through these
helpers, so a UTF-16 file, stray non-UTF-8 bytes, a byte-order mark, 2000 levels of nested
brackets or a 5000-digit integer each give one clear error instead of a ``UnicodeDecodeError``,
``RecursionError`` or ``ValueError`` from deep inside the standard library.

The helpers raise the caller's exception class (``SceneError``, ``TraceError``, ``SpecError``,
...), so each layer keeps its own error type; like :mod:`stepstl.errors` this module sits below
every package and imports none of them.
"""

from __future__ import annotations

import codecs
import json
import math
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

#: Deepest nesting of lists/objects accepted in JSON or YAML input. Specs, scenes and traces
#: need fewer than 10 levels; the limit keeps every later recursive walk far from Python's
#: recursion limit.
MAX_DEPTH = 64

#: Longest run of digits accepted in an integer literal. A float holds about 17 significant
#: digits and overflows past 309; 400 digits is beyond any meaningful value and far below
#: Python's int-to-str limit (4300 digits), so such a number is reported, not a crash.
MAX_INT_DIGITS = 400

_BOMS = (
    (codecs.BOM_UTF32_LE, "utf-32-le"), (codecs.BOM_UTF32_BE, "utf-32-be"),
    (codecs.BOM_UTF8, "utf-8"), (codecs.BOM_UTF16_LE, "utf-16-le"),
    (codecs.BOM_UTF16_BE, "utf-16-be"),
)
_SURROGATE = re.compile("[\ud800-\udfff]")

ErrorFactory = Callable[[str], Exception]


def decode(data: bytes, what: str, error: ErrorFactory) -> str:
    """Text of ``data``: UTF-8 (a byte-order mark is dropped) or UTF-16/32 with a BOM.

    Args:
        data: raw bytes.
        what: how to name the source in a message, e.g. ``"scene file 'a.yaml'"``.
        error: exception class (or factory) to raise, called with the message.

    Raises:
        error: the bytes are not UTF-8 and carry no UTF-16/32 byte-order mark.
    """
    for bom, encoding in _BOMS:
        if data.startswith(bom):
            try:
                return data[len(bom):].decode(encoding)
            except UnicodeDecodeError as exc:
                raise error(f"{what} starts with a {encoding.upper()} byte-order mark but is not "
                            f"valid {encoding.upper()} (byte {exc.start + len(bom)}); save it "
                            "again as UTF-8") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        hint = ("it looks like UTF-16 without a byte-order mark"
                if data[1:2] == b"\x00" or data[:1] == b"\x00" else
                f"the byte 0x{data[exc.start]:02x} at offset {exc.start} is not UTF-8")
        raise error(f"{what} is not UTF-8 text ({hint}); save it as UTF-8") from None
    if "\x00" in text:  # valid UTF-8, but no text file holds NUL: UTF-16 without its mark
        raise error(f"{what} holds NUL bytes (it looks like UTF-16 without a byte-order mark, "
                    "or a binary file); save it as UTF-8 text")
    return text


def read_text(path: str | Path, what: str, error: ErrorFactory) -> str:
    """Read and :func:`decode` a file; an unreadable file raises ``error`` naming it."""
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise error(f"cannot read {what}: {exc.strerror or exc}") from None
    return decode(data, what, error)


def check_depth(data: Any, what: str, error: ErrorFactory, limit: int = MAX_DEPTH) -> Any:
    """Return ``data`` unchanged, or raise ``error`` when lists/dicts nest deeper than ``limit``.

    Iterative, so it is safe on any depth the parser produced; a container reached again (a
    YAML alias: "billion laughs" builds 10^9 paths from a few kB) is walked again only when
    reached deeper than before, so the walk is at most ``limit`` x the number of containers.
    """
    deepest: dict[int, int] = {}
    stack = [(data, 1)]
    while stack:
        item, depth = stack.pop()
        if isinstance(item, dict):
            children = item.values()
        elif isinstance(item, (list, tuple)):
            children = item
        else:
            continue
        if deepest.get(id(item), 0) >= depth:
            continue
        deepest[id(item)] = depth
        if depth > limit:
            raise error(f"{what} nests lists/objects more than {limit} levels deep; nothing "
                        "stepstl reads needs that many, so flatten it")
        stack.extend((child, depth + 1) for child in children)
    return data


def _bracket_depth(text: str) -> int:
    """Deepest bracket nesting of JSON-like text, ignoring brackets inside strings."""
    depth = deepest = 0
    in_string = escaped = False
    for ch in text:
        if in_string:
            if escaped:
                escaped = False
            elif ch == "\\":
                escaped = True
            elif ch == '"':
                in_string = False
        elif ch == '"':
            in_string = True
        elif ch in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif ch in "]}":
            depth -= 1
    return deepest


_BIG_INT = re.compile(r"(?<![\w.])-?\d{%d,}" % (MAX_INT_DIGITS + 1))


def loads_json(text: str | bytes, what: str, error: ErrorFactory) -> Any:
    """Parse JSON text with bounded nesting and number sizes.

    Raises:
        error: not JSON, nested deeper than :data:`MAX_DEPTH`, or an integer of more than
            :data:`MAX_INT_DIGITS` digits. The message names ``what`` and the position.
    """
    if isinstance(text, bytes):
        text = decode(text, what, error)
    text = text.removeprefix("\ufeff")
    if _bracket_depth(text) > MAX_DEPTH:
        raise error(f"{what} nests lists/objects more than {MAX_DEPTH} levels deep; nothing "
                    "stepstl reads needs that many, so flatten it")
    try:
        data = json.loads(text, parse_int=_parse_int(what, error), parse_float=_parse_float,
                          parse_constant=_no_constant)
    except json.JSONDecodeError as exc:
        raise error(f"{what} is not valid JSON: {exc.msg} at line {exc.lineno}, column "
                    f"{exc.colno}") from None
    except _NotJson as exc:
        raise error(f"{what}: {exc}") from None
    except (RecursionError, ValueError) as exc:  # belt and braces: the pre-scan should stop both
        raise error(f"{what} cannot be read as JSON: {exc}") from None
    return check_depth(data, what, error)


class _NotJson(Exception):
    pass


def _no_constant(name: str) -> Any:
    raise _NotJson(f"{name} is not a JSON number; write a finite number")


def _parse_float(text: str) -> float:
    value = float(text)
    if math.isinf(value):
        raise _NotJson(f"{text} is beyond the float range (about 1.8e308); write a realistic "
                       "number")
    return value


def _parse_int(what: str, error: ErrorFactory) -> Callable[[str], int]:
    def parse(digits: str) -> int:
        if len(digits.lstrip("-")) > MAX_INT_DIGITS:
            raise _NotJson(f"an integer with {len(digits.lstrip('-'))} digits is too large "
                           f"(at most {MAX_INT_DIGITS} digits); write a realistic number")
        return int(digits)
    return parse


def loads_yaml(text: str, what: str, error: ErrorFactory) -> Any:
    """Parse YAML (safe loader) with bounded nesting and number sizes.

    Raises:
        error: not YAML, nested deeper than :data:`MAX_DEPTH`, or a huge integer.
    """
    import yaml

    text = text.removeprefix("\ufeff")
    if _BIG_INT.search(text):
        raise error(f"{what} holds an integer of more than {MAX_INT_DIGITS} digits; write a "
                    "realistic number")
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise error(f"{what} is not valid YAML: {exc}") from None
    except (RecursionError, ValueError) as exc:
        raise error(f"{what} cannot be read as YAML ({type(exc).__name__}: nesting too deep or "
                    "a number too large); flatten it") from None
    return check_depth(data, what, error)


def printable(text: str) -> str:
    """``text`` with lone surrogates (undecodable bytes from argv or a file) shown as
    ``\\udcxx`` escapes, so it can be printed, written as UTF-8 or drawn by matplotlib."""
    if not _SURROGATE.search(text):
        return text
    return _SURROGATE.sub(lambda m: f"\\u{ord(m.group()):04x}", text)


#: Text shaped like a credential: an HTTP bearer token, or an API key with a provider prefix
#: (``sk-...``, ``hf_...``). Redacted wherever text leaves the process.
_TOKEN = re.compile(
    r"(?i)(\bbearer\s+)[A-Za-z0-9._~+/=-]{8,}"
    r"|\b(?:sk|hf|gsk|xai|ghp|glpat)[-_](?=[A-Za-z_-]*\d)[A-Za-z0-9_-]{16,}"
)
REDACTED = "[redacted]"
MIN_SECRET = 8


def redact(text: str, secrets: tuple[str, ...] | list[str] = ()) -> str:
    """``text`` with every secret in ``secrets`` (e.g. the configured API key) and anything
    shaped like a bearer token or provider key replaced by ``[redacted]``.

    A secret shorter than :data:`MIN_SECRET` characters is a placeholder such as ``"none"``
    (what local servers accept), not a key; hunting for it would garble ordinary words.
    """
    for secret in secrets:
        if secret and len(secret) >= MIN_SECRET and secret in text:
            text = text.replace(secret, REDACTED)
    return _TOKEN.sub(lambda m: (m.group(1) or "") + REDACTED, text)


__all__ = ["REDACTED", "redact", "MAX_DEPTH", "MAX_INT_DIGITS", "check_depth", "decode", "loads_json", "loads_yaml",
           "printable", "read_text"]
