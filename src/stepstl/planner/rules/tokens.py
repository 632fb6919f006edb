"""Pass 1 of the formalizer: lower-cased words with their character spans.

Contractions are expanded ("don't" -> "do not"); number words before a unit are read as numbers
("three inches" -> 3 inches); speed units are merged ("10 cm / s" -> ``cm/s``).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from stepstl.planner import quantities as q

_CONTRACTIONS = {
    "don't": ("do", "not"), "doesn't": ("does", "not"), "isn't": ("is", "not"),
    "aren't": ("are", "not"), "can't": ("can", "not"), "won't": ("will", "not"),
    "it's": ("it", "is"), "there's": ("there", "is"), "mustn't": ("must", "not"),
    "shouldn't": ("should", "not"),
}
_TOKEN = re.compile(r"\d+(?:\.\d+)?|[a-z][a-z0-9_]*(?:'[a-z]+)?|[^\s\w]|_")
SENTENCE_END = (".", ";", "!", "?")



@dataclass(frozen=True)
class Tok:
    """A normalized word and the characters ``[start, end)`` of the instruction it came from."""

    word: str
    start: int
    end: int


def tokenize(text: str) -> list[Tok]:
    """Normalized words of ``text`` (see the module docstring, pass 1)."""
    low = "".join(c.lower() if len(c.lower()) == 1 else c for c in text).replace("\u2019", "'")
    toks: list[Tok] = []
    for m in _TOKEN.finditer(low):
        w, s, e = m.group(), m.start(), m.end()
        if w in _CONTRACTIONS:
            toks += [Tok(part, s, e) for part in _CONTRACTIONS[w]]
        elif w.endswith("n't"):
            toks += [Tok(w[:-3], s, e), Tok("not", s, e)]
        else:
            toks.append(Tok(w, s, e))
    words = [t.word for t in toks]
    out: list[Tok] = []
    i = 0
    while i < len(toks):
        got = q.read_number_words(words, i)
        if got is not None:
            value, j = got
            nxt = words[j] if j < len(words) else ""
            unit_follows = nxt in q.UNIT_WORDS and not (nxt == "in" and words[i] == "one")
            if unit_follows:
                out.append(Tok(f"{value:g}", toks[i].start, toks[j - 1].end))
                i = j
                continue
        out.append(toks[i])
        i += 1
    merged: list[Tok] = []
    words = [t.word for t in out]
    i = 0
    while i < len(out):
        if words[i] in q.LENGTH_UNITS and i > 0 and q.is_number(words[i - 1]):
            j = q.per_second(words, i + 1)
            if j is not None:
                merged.append(Tok(f"{words[i]}/s", out[i].start, out[j - 1].end))
                i = j
                continue
        merged.append(out[i])
        i += 1
    return merged


__all__ = ["SENTENCE_END", "Tok", "tokenize"]
