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
    "shouldn't": ("should", "not"), "i'd": ("i", "would"), "i'm": ("i", "am"),
    "we'd": ("we", "would"), "let's": ("let", "us"), "you'd": ("you", "would"),
    "that's": ("that", "is"), "what's": ("what", "is"), "i'll": ("i", "will"),
    "here's": ("here", "is"), "you're": ("you", "are"), "we're": ("we", "are"),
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
    # lower-case without changing lengths (spans index the original text)
    low = text.lower() if text.isascii() else "".join(
        c.lower() if len(c.lower()) == 1 else c for c in text)
    low = low.replace("\u2019", "'")
    toks: list[Tok] = []
    for m in _TOKEN.finditer(low):
        w, s, e = m.group(), m.start(), m.end()
        if w in _CONTRACTIONS:
            toks += [Tok(part, s, e) for part in _CONTRACTIONS[w]]
        elif w.endswith("n't"):
            toks += [Tok(w[:-3], s, e), Tok("not", s, e)]
        elif w.endswith("'s"):  # possessive: "the mug's far side"
            toks += [Tok(w[:-2], s, e - 2), Tok("'s", e - 2, e)]
        else:
            toks.append(Tok(w, s, e))
    toks = _abbreviation_dots(toks, text)
    words = [t.word for t in toks]
    out: list[Tok] = []
    i = 0
    while i < len(toks):
        if words[i] not in _NUMBERISH and not words[i][:1].isdigit():
            out.append(toks[i])  # the common case: not a number
            i += 1
            continue
        got = q.read_number_words(words, i)
        digits = got is None and q.is_number(words[i])
        if digits:
            got = float(words[i]), i + 1
        if got is not None:
            value, j = got
            word = words[i] if digits else f"{value:g}"
            nxt = words[j] if j < len(words) else ""
            unit_follows = nxt in q.UNIT_WORDS and not (nxt == "in" and words[i] == "one")
            if unit_follows and not digits:
                out.append(Tok(word, toks[i].start, toks[j - 1].end))
                i = j
                continue
            if i > 0 and words[i - 1] == "for" and (nxt == "" or nxt in _CLAUSE_END):
                # "hold it there for three": a bare count after "for" is seconds
                out += [Tok(word, toks[i].start, toks[j - 1].end),
                        Tok("s", toks[j - 1].end, toks[j - 1].end)]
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
    return _time_points(merged)


def _time_points(toks: list[Tok]) -> list[Tok]:
    """ "t=3" / "t = 3 s" -> "3 s": a time written as a point on the task's clock reads as
    seconds wherever a time can stand ("at t=3", "by t=5", "between t=2 and t=6")."""
    words = [t.word for t in toks]
    if "=" not in words:
        return toks
    out: list[Tok] = []
    i = 0
    while i < len(toks):
        if (words[i] == "t" and i + 2 < len(toks) and words[i + 1] == "="
                and q.is_number(words[i + 2])):
            num = toks[i + 2]
            out.append(Tok(num.word, toks[i].start, num.end))
            if not (i + 3 < len(toks) and words[i + 3] in q.TIME_UNITS):
                out.append(Tok("s", num.end, num.end))
            i += 3
            continue
        out.append(toks[i])
        i += 1
    return out


_NUMBERISH = frozenset(q.NUMBER_WORDS) | {"a", "an"}
_CLAUSE_END = frozenset({".", ",", ";", "!", "?", "then", "and", "before", "after"})
#: Abbreviated units written with a dot ("2 in. left of", "4 secs.", "3 ft.").
_DOTTED = frozenset({"in", "ft", "sec", "secs", "min", "mins", "cm", "mm", "m", "s"})


def _abbreviation_dots(toks: list[Tok], text: str) -> list[Tok]:
    """Drop the dot of "2 in. left of ..." (a number, a unit, a dot, then a lower-case word)."""
    out: list[Tok] = []
    for k, t in enumerate(toks):
        if (t.word == "." and 2 <= k < len(toks) - 1 and toks[k - 1].word in _DOTTED
                and q.is_number(toks[k - 2].word) and text[toks[k + 1].start].islower()):
            continue
        out.append(t)
    return out


#: Word sequences that carry no content (politeness, hedges, asides), dropped wherever they stand.
FILLER_PHRASES: tuple[tuple[str, ...], ...] = tuple(sorted((tuple(p.split()) for p in (
    "could you please", "could you", "can you please", "can you", "would you please",
    "would you", "will you", "would you mind", "i need you to", "i want you to",
    "i would like you to", "i would love you to", "go ahead and", "make sure to",
    "make sure that", "make sure", "be sure to", "please make sure", "if you can",
    "if you could", "if you do not mind", "thank you very much", "thank you so much",
    "thanks a lot", "thanks so much", "many thanks", "cheers", "thank you", "thanks", "ok so",
    "okay so", "hey",
    "hi", "hello", "so that is it", "without touching anything else",
    "without disturbing anything else", "without touching other things", "try to",
    "for me", "please", "kindly", "carefully", "gently", "making sure that", "making sure",
    "what i would like you to do is", "what i want you to do is", "what i need you to do is",
    "here is what to do :", "i would appreciate it if you could",
    "i would appreciate it if you would", "i would appreciate it if", "it would be great if",
    "it would be nice if", "it would be good if", "it'd be great if", "it'd be nice if",
    "would you be so kind as to", "do me a favour and", "do me a favor and", "your task is to", "the task is to", "your job is to",
    "here is the plan", "here is the plan :", "here is what i need", "here is what i want",
    "what i need is", "what i want is", "what i would like is", "when you get a chance",
    "when you have a moment", "when you are done", "once you are done", "in that order",
    "you must to", "you must", "you need to", "please you", "you have to",
)), key=len, reverse=True))
_FILLERS_BY_FIRST: dict[str, list[tuple[str, ...]]] = {}
for _p in FILLER_PHRASES:
    _FILLERS_BY_FIRST.setdefault(_p[0], []).append(_p)
#: Hedges dropped before a number ("about 5 cm", "roughly 2 s").
HEDGES = frozenset({"about", "around", "roughly", "approximately", "approx", "some",
                    "circa", "nearly", "almost"})


#: Lab-notebook labels that open a line ("Step 1:", "Task:", "1)"): dropped, the line's end kept.
_LABELS = frozenset({"step", "task", "protocol", "trial", "run", "goal", "todo", "instruction",
                     "instructions", "procedure"})


def notation(toks: list[Tok]) -> list[Tok]:
    """Lab-notebook notation read as words: "X -> Y" is "X to Y"; a label opening a line
    ("Step 1:", "Task:", "Trial 3:", "1)", "2.") is dropped (a sentence end stands in its place,
    so numbered steps stay apart); "t < 8 s" is "by 8 s"; "(deadline 6 s)" is "by 6 s"."""
    words = [t.word for t in toks]
    out: list[Tok] = []
    i = 0
    while i < len(toks):
        w = words[i]
        line_start = not out or out[-1].word in SENTENCE_END + (":",)
        nxt = words[i + 1] if i + 1 < len(words) else ""
        if w == "-" and nxt == ">":
            out.append(Tok("to", toks[i].start, toks[i + 1].end))
            i += 2
            continue
        if line_start and w in _LABELS and (nxt == ":" or (
                q.is_number(nxt) and i + 2 < len(words) and words[i + 2] == ":")):
            i += 2 if nxt == ":" else 3
            if out and out[-1].word not in SENTENCE_END:
                out.append(Tok(".", toks[i - 1].start, toks[i - 1].end))
            continue
        if line_start and q.is_number(w) and nxt == ")":
            i += 2
            continue
        if w == "t" and nxt in ("<", "\u2264") and i + 2 < len(words) and q.is_number(words[i + 2]):
            out.append(Tok("by", toks[i].start, toks[i + 1].end))
            i += 2
            continue
        if w == "(" and nxt == "deadline":
            out.append(Tok("by", toks[i].start, toks[i + 1].end))
            i += 2
            continue
        if w == "(" and nxt in ("by", "within", "in", "before"):
            i += 1
            continue
        if w == ")" and out and out[-1].word in q.TIME_UNITS:
            i += 1
            continue
        out.append(toks[i])
        i += 1
    return out


def drop_fillers(toks: list[Tok]) -> list[Tok]:
    """``toks`` without filler phrases and hedges (see :data:`FILLER_PHRASES`, :data:`HEDGES`)."""
    words = [t.word for t in toks]
    out: list[Tok] = []
    i = 0
    while i < len(toks):
        hit = next((p for p in _FILLERS_BY_FIRST.get(words[i], ())
                    if tuple(words[i:i + len(p)]) == p), None)
        if hit is not None:
            i += len(hit)
            continue
        if not out and words[i] in ("so", "well", "alright", "right", "now", "ok", "okay") \
                and i + 1 < len(words) and words[i + 1] == ",":  # a leading "so," / "well,"
            i += 2
            continue
        if words[i] in HEDGES and i + 1 < len(words) and q.is_number(words[i + 1]):
            i += 1
            continue
        if words[i] == "robot" and (i == 0 or words[i - 1] in (",", "hey", "ok", "okay")) \
                and (i + 1 >= len(words) or words[i + 1] in (",", ":")):
            i += 2 if i + 1 < len(words) else 1
            continue
        out.append(toks[i])
        i += 1
    return notation(out)  # after the fillers: "Please step 1: ..."


def merge_compounds(toks: list[Tok], compounds: dict[tuple[str, ...], str]) -> list[Tok]:
    """Join multi-word nouns of the scene ("paper towel" -> ``paper_towel``) into one token."""
    if not compounds:
        return toks
    words = [t.word for t in toks]
    longest = sorted(compounds, key=len, reverse=True)
    out: list[Tok] = []
    i = 0
    firsts = {c[0] for c in longest}
    while i < len(toks):
        hit = None if words[i] not in firsts else next(
            (c for c in longest if tuple(words[i:i + len(c)]) == c), None)
        if hit is not None:
            out.append(Tok(compounds[hit], toks[i].start, toks[i + len(hit) - 1].end))
            i += len(hit)
            continue
        out.append(toks[i])
        i += 1
    return out


__all__ = ["FILLER_PHRASES", "HEDGES", "SENTENCE_END", "Tok", "drop_fillers", "merge_compounds",
           "tokenize"]
