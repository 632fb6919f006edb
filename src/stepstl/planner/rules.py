"""The offline formalizer: a deterministic, rule-based System 2 for a controlled fragment of English.

``RuleBasedPlanner().plan(request)`` turns an instruction such as "Within 5 to 8 seconds, put the
red cube 8 cm left of the pink mug, avoiding the stove" into a :class:`~stepstl.spec.TaskSpec`.
It works in four passes, each accounting for every word:

1. **Tokens.** Lower-cased words with their character spans; contractions expanded ("don't" ->
   "do not"); number words before a unit read as numbers ("three inches" -> 3 inches); speed
   units merged ("10 cm / s" -> ``cm/s``); politeness fillers (see ``lexicon.FILLERS``) dropped.
2. **Constraint phrases.** Regular patterns over the word string find avoidance ("avoid",
   "stay away from", "keep clear of", "don't touch", "without passing over", ... with an optional
   margin), clearance ("keeping 4 cm above the other objects", "with 5 cm clearance"), speed
   ("slowly" = 0.1 m/s, "very slowly" = 0.05 m/s, "at most 10 cm/s") and timing ("within 5 to 8
   s" window, "within / by / before / no later than" deadline, "no sooner than / not before /
   after / at least" earliest time, "for N s" hold). Each phrase is replaced by a marker; its
   words become the constraint's ``text``. Wait phrases ("wait at least 2 s") are protected.
3. **Clauses.** A recursive-descent parser reads the sequence: clauses joined by ", and then
   after that finally next", "or" alternatives, "if ... , ... otherwise ..." / "... unless ..."
   / "... if ..." conditionals. Clause verbs: put/place/move/bring/set down/drop/carry/take
   (place), pick up/grab/grasp/lift (pick), stack, push/slide/shove/nudge, hover, wait/pause,
   go/return home, go to / move the gripper to (move_to; "above" makes it a hover), hold/keep it
   there (a hold on the previous goal), sort / put every ... of its colour (identity sorting),
   build a tower ... at the bottom (stacking orders). A clause without a verb reuses the last
   one ("stack green on blue, then red on green").
4. **Grounding.** Noun phrases resolve to entities (:mod:`stepstl.planner.lexicon`); relations
   become skills with SI offsets (left = -x, right = +x, in front of = -y, behind = +y);
   conditions are evaluated on the poses the earlier subtasks leave; "or" alternatives are
   tried in stated order and the first whose compiled plan passes
   :func:`~stepstl.compiler.check_consistency` is kept.

Scope: timing phrases attach to the goal subtask of their clause (the place, not the pick),
task-anchored. Avoid / clearance / speed phrases are global in a one-clause instruction, when
introduced by "while" or marked "throughout" / "at all times", or when they stand as their own
comma-separated segment at the start or end of the instruction; otherwise they attach to every
subtask of their clause (a phrase standing between two clauses belongs to the one before it).
"""

from __future__ import annotations

import copy
import logging
import math
import re
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

from stepstl.errors import EntityReferenceError, FormalizationError, PlannerError
from stepstl.planner import quantities as q
from stepstl.planner.base import PlanRequest
from stepstl.planner.lexicon import (
    COLORS,
    FILLERS,
    SIZE_WORDS,
    Context,
    Phrase,
    Vocabulary,
    listing,
    read_phrase,
    resolve,
)
from stepstl.spec import validate
from stepstl.spec.schema import TaskSpec
from stepstl.world.scene import Role

log = logging.getLogger(__name__)

#: What the formalizer understands, for error messages.
UNDERSTOOD = (
    "verbs: put, place, move, bring, set down, drop, carry, take, pick up, grab, grasp, lift, "
    "stack, push, slide, hover, wait, go home, return home, go to, move the gripper to, sort, "
    "build a tower, hold it there; relations: left of, right of, in front of, behind, above, "
    "on, onto, on top of, in, into, next to, beside, between ... and ...; constraints: avoid, "
    "stay away from, keep clear of, don't touch, with a N cm margin, keeping N cm above, with N "
    "cm clearance, slowly, at most N cm/s, within A to B s, within / by / before N s, no sooner "
    "than / not before / after N s, for N s; logic: and, then, or, if ... otherwise ..., unless"
)

_CONTRACTIONS = {
    "don't": ("do", "not"), "doesn't": ("does", "not"), "isn't": ("is", "not"),
    "aren't": ("are", "not"), "can't": ("can", "not"), "won't": ("will", "not"),
    "it's": ("it", "is"), "there's": ("there", "is"), "mustn't": ("must", "not"),
    "shouldn't": ("should", "not"),
}
_TOKEN = re.compile(r"\d+(?:\.\d+)?|[a-z][a-z0-9_]*(?:'[a-z]+)?|[^\s\w]|_")
_SENTENCE_END = (".", ";", "!", "?")
_DEFAULT_GAP = 0.03  # m of free space between neighbours for "next to" / "left of" without a number
_SLOW = 0.1  # m/s for "slowly"


# --------------------------------------------------------------------------------------------
# tokens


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


# --------------------------------------------------------------------------------------------
# parse tree (internal, built once per request)


@dataclass(frozen=True)
class Item:
    """A constraint phrase found in pass 2.

    Attributes:
        kind: constraint kind (``avoid``, ``time_window``, ...).
        values: its SI fields (``margin``, ``start``, ``by``, ...).
        phrases: what it applies to (avoid, safe_height), unresolved.
        text: the instruction words.
        forced_global: "while" / "throughout" / "at all times" made it global.
    """

    kind: str
    values: dict[str, float]
    phrases: tuple[Phrase, ...]
    text: str
    forced_global: bool = False

    @property
    def timing(self) -> bool:
        return self.kind in ("time_window", "deadline", "not_before", "hold_for")


@dataclass(frozen=True)
class Relation:
    """A spatial relation as written: ``kind`` is one of left, right, front, behind, on, in,
    above, next, between, to; ``distance`` in metres when a number was given."""

    kind: str
    refs: tuple[Phrase, ...]
    distance: float | None = None
    text: str = ""


@dataclass
class Clause:
    """One action as written (mutable while the parser attaches constraint markers).

    ``kind`` is one of pick, place, push, stack, hover, move_to, wait, home, sort; ``start`` and
    ``end`` are word indices of the parser's stream (constraint markers between them belong to
    the clause).
    """

    kind: str
    text: str
    start: int
    end: int = 0
    objects: tuple[Phrase, ...] = ()
    relation: Relation | None = None
    chain: tuple[Phrase, ...] = ()  # stack: top to bottom
    pool: Phrase | None = None  # "stack the cubes with red on green": where bare colours live
    value: float | None = None  # hover height, wait duration
    sort_objects: str | None = None
    sort_containers: str | None = None
    sort_partial: bool = False
    items: list[Item] = field(default_factory=list)
    notes: tuple[str, ...] = ()
    negated: bool = False  # "don't put ... before 3 s": the earliest time, not a deadline


@dataclass(frozen=True)
class Condition:
    """A condition of "if" / "unless": ``subject`` is on / in / left of / within ... ``ref``."""

    text: str
    subject: Phrase
    kind: str  # on empty left right front behind within near
    ref: Phrase | None = None
    distance: float | None = None
    negated: bool = False  # "is not"
    unless: bool = False  # introduced by "unless": the clause runs when the text is false


@dataclass
class Choice:
    """Alternatives joined by "or", in stated order; ``labels`` are their words."""

    text: str
    alternatives: list[list[Any]]
    labels: list[str]


@dataclass
class Cond:
    """Steps guarded by a condition, with the steps of "otherwise"."""

    condition: Condition
    then: list[Any]
    otherwise: list[Any]


# --------------------------------------------------------------------------------------------
# pass 2: constraint phrases


def _alt(words: Sequence[str]) -> str:
    return "|".join(re.escape(w) for w in sorted(set(words), key=len, reverse=True))


_NUM = r"\d+(?:\.\d+)?"
_LU = _alt(q.LENGTH_UNITS)
_TU = _alt(q.TIME_UNITS)
_SU = _alt(q.SPEED_UNITS)
_TRAIL = (r"(?: (?:from now|from the start|after the start|after starting|have passed|has passed"
          r"|have elapsed|has elapsed|into the task|at the latest|or less|or sooner|or more"
          r"|or later|in total|of the start|of starting))?")
_SCOPE = (r"throughout(?: the (?:whole |entire )?(?:task|motion))?|at all times|the whole time"
          r"|all the time|the entire time|during the whole task|always")
_AV_VERB = (
    r"avoid|avoiding|avoids|stay away from|staying away from|keep away from|keeping away from"
    r"|keep clear of|keeping clear of|stay clear of|staying clear of|steer clear of"
    r"|steering clear of|go around|going around|moving around"
    r"|(?:do not|never|without|not) (?:touch|touching|go near|going near|come near|coming near"
    r"|get close to|getting close to|pass over|passing over|go over|going over|hit|hitting"
    r"|bump into|bumping into|knock over|knocking over|collide with|colliding with)"
)
_MARGIN = (rf"(?: ,)? (?:by (?:at least |a margin of )?(?P<m1>{_NUM} (?:{_LU}))"
           rf"|with (?:a |an )?(?:margin of |clearance of |distance of )?(?:at least )?"
           rf"(?P<m3>{_NUM} (?:{_LU}))(?: margin| clearance| buffer)?"
           rf"|keeping (?:at least )?(?:a )?(?P<m4>{_NUM} (?:{_LU})) (?:margin|distance|away))")
_OBJS = (r"(?:the )?(?:other |all |all the |any )?(?:objects|things|items|everything|stuff)"
         r"(?: on the table)?")


class _Extractor:
    """Pass 2 over the word string; consumed words are masked with ``#``."""

    def __init__(self, toks: list[Tok], instruction: str, vocab: Vocabulary) -> None:
        self.toks = toks
        self.instruction = instruction
        self.vocab = vocab
        self.used = [False] * len(toks)
        self.items: dict[int, Item] = {}  # first token index -> item
        heads: set[str] = set()
        for noun in list(vocab.nouns) + ["object", "thing", "item", "obstacle"]:
            heads |= {noun, noun + "s", noun + "es"}
        adj = _alt(sorted(COLORS) + sorted(SIZE_WORDS) + ["other"])
        hd = _alt(sorted(heads))
        names = _alt(sorted(vocab.names))
        one = (rf"(?:the )?(?:{_alt(SIZE_WORDS)}) of the (?:\w+ )?(?:{hd})"
               rf"|(?:(?:the|a|an|any|all the|all|both|every|each) )?(?:(?:{adj}) )*(?:{hd})"
               rf"|(?:{names})|it|them")
        self.ents = rf"(?:{one})(?:(?: ,(?: and| or)?| and| or) (?:{one}))*"

    def text_of(self, a: int, b: int) -> str:
        return self.instruction[self.toks[a].start:self.toks[b - 1].end]

    def _string(self) -> tuple[str, list[int]]:
        parts, starts, pos = [], [], 0
        for t, used in zip(self.toks, self.used):
            w = "#" if used else t.word
            parts.append(w)
            starts.append(pos)
            pos += len(w) + 1
        return " ".join(parts), starts

    def _find(self, pattern: str) -> Iterator[tuple[re.Match[str], int, int]]:
        rx = re.compile(rf"(?<!\S)(?:{pattern})(?!\S)")
        while True:
            s, starts = self._string()
            m = rx.search(s)
            if m is None:
                return
            a = _tok_at(starts, m.start())
            b = _tok_at(starts, m.end() - 1) + 1
            yield m, a, b

    def _span(self, m: re.Match[str], group: str, starts: list[int]) -> tuple[int, int] | None:
        if m.group(group) is None:
            return None
        return _tok_at(starts, m.start(group)), _tok_at(starts, m.end(group) - 1) + 1

    def protect(self, a: int, b: int) -> None:
        for k in range(a, b):
            self.used[k] = True

    def consume(self, pattern: str, make) -> None:
        for m, a, b in self._find(pattern):
            _, starts = self._string()
            item = make(m, starts, self.text_of(a, b))
            self.protect(a, b)
            self.items[a] = item

    def phrases(self, m: re.Match[str], group: str, starts: list[int]) -> tuple[Phrase, ...]:
        span = self._span(m, group, starts)
        if span is None:
            return ()
        words = [t.word for t in self.toks]
        out, i = [], span[0]
        while i < span[1]:
            if words[i] in (",", "and", "or"):
                i += 1
                continue
            got = read_phrase(words, i, self.vocab)
            if got is None:
                rest = self.text_of(i, span[1])
                raise FormalizationError(
                    f"could not map '{rest}' in '{self.text_of(*span)}' as entities; name them "
                    "like 'the stove', 'the blue bowl' or 'the obstacles'",
                    instruction=self.instruction, unmapped=(rest,))
            ph, j = got
            out.append(Phrase(**{**ph.__dict__, "text": self.text_of(i, j)}))
            i = j
        return tuple(out)

    def run(self) -> None:
        # protect waits ("wait at least 2 s" is a wait, not an earliest time)
        wait = (rf"(?:wait|pause|stay still|hold still|remain still|sit still|stop)(?: for)?"
                rf"(?: at least| about| around| roughly| exactly)? {_NUM} (?:{_TU})")
        waits = []
        for _m, a, b in self._find(wait):
            self.protect(a, b)
            waits.append((a, b))
        ents = self.ents
        sc = rf"(?P<s1>(?:{_SCOPE})(?: ,)? )?"
        sc2 = rf"(?P<s2> (?:, )?(?:{_SCOPE}))?"
        pre = r"(?P<pre>(?:while|and|but|all while) )?"

        def fglob(m: re.Match[str]) -> bool:
            d = m.groupdict()
            return bool(d.get("s1") or d.get("s2") or (d.get("pre") or "").startswith(("while", "all")))

        def num(s: str) -> tuple[float, str]:
            a, b = s.split(" ")
            return float(a), b

        def avoid(m, starts, text):
            vals = {}
            for g in ("m1", "m2", "m3", "m4"):
                if m.groupdict().get(g):
                    v, u = num(m.group(g))
                    vals["margin"] = q.length(v, u)
            return Item("avoid", vals, self.phrases(m, "ents", starts), text, fglob(m))

        self.consume(
            rf"{sc}{pre}(?:stay|staying|keep|keeping|remain|remaining) (?:at least )?"
            rf"(?P<m2>{_NUM} (?:{_LU})) away from (?P<ents>{ents}){sc2}", avoid)
        self.consume(rf"{sc}{pre}(?:{_AV_VERB}) (?P<ents>{ents})(?:{_MARGIN})?{sc2}", avoid)

        def safe(m, starts, text):
            v, u = num(m.group("c"))
            ph = self.phrases(m, "ents", starts) if m.groupdict().get("ents") else ()
            return Item("safe_height", {"clearance": q.length(v, u)}, ph, text, fglob(m))

        self.consume(
            rf"{sc}{pre}(?:keep|keeping|stay|staying|remain|remaining|flying|moving|passing)"
            rf" (?:at least )?(?P<c>{_NUM} (?:{_LU})) (?:of clearance )?(?:above|over) "
            rf"(?:{_OBJS}|(?P<ents>{ents})){sc2}", safe)
        self.consume(
            rf"{sc}{pre}with (?:a |an )?(?:(?:safety )?clearance of (?:at least )?(?P<c>{_NUM} "
            rf"(?:{_LU}))|(?:at least )?(?P<c2>{_NUM} (?:{_LU})) (?:of )?(?:safety )?clearance)"
            rf"(?: (?:above|over) (?:{_OBJS}|(?P<ents>{ents})))?{sc2}",
            lambda m, st, t: safe(_Alias(m, {"c": m.group("c") or m.group("c2")}), st, t))

        def spd(m, starts, text):
            v, u = num(m.group("v"))
            return Item("speed_limit", {"max_speed": q.speed(v, u)}, (), text, fglob(m))

        self.consume(
            rf"{sc}{pre}(?:(?:moving|going|move|go) )?(?:at |with )?(?:a )?(?:(?:speed|speed limit"
            rf"|maximum speed|max speed|top speed) of )?(?:(?:at most|no faster than|not faster "
            rf"than|under|below|less than|up to|no more than|a maximum of|max) )?"
            rf"(?P<v>{_NUM} (?:{_SU}))(?: or (?:less|slower))?{sc2}", spd)
        self.consume(
            rf"{sc}{pre}(?:(?:moving|move|go|going) )?(?P<very>very )?slowly{sc2}",
            lambda m, st, t: Item("speed_limit",
                                  {"max_speed": _SLOW / 2 if m.group("very") else _SLOW},
                                  (), t, fglob(m)))

        def hold(m, starts, text):
            v, u = num(m.group("d"))
            return Item("hold_for", {"duration": q.duration(v, u)}, (), text)

        self.consume(
            rf"(?:(?:and )?(?:hold|keep|leave|stay|remain)(?: it| them)?(?: there| in place"
            rf"| still| steady| put| in position| in that position)? )?for (?:at least |about "
            rf"|around |roughly |a full )?(?P<d>{_NUM} (?:{_TU}))", hold)

        def window(m, starts, text):
            u = m.group("u")
            return Item("time_window", {"start": q.duration(float(m.group("a")), u),
                                        "end": q.duration(float(m.group("b")), u)}, (), text)

        self.consume(
            rf"(?:within|in|between|from|during|somewhere between|at some point between) "
            rf"(?:the )?(?P<a>{_NUM})(?: (?:{_TU}))? (?:to|and|-) (?P<b>{_NUM}) (?P<u>{_TU})"
            rf"{_TRAIL}", window)

        def timed(kind, key):
            def make(m, starts, text):
                v, u = num(m.group("t"))
                return Item(kind, {key: q.duration(v, u)}, (), text)
            return make

        self.consume(
            rf"(?:no sooner than|not sooner than|not before|no earlier than|not earlier than"
            rf"|not until|only after|after|at the earliest at|at the earliest after|at least)"
            rf" (?P<t>{_NUM} (?:{_TU})){_TRAIL}", timed("not_before", "after"))
        self.consume(
            rf"(?:within the first|within|in under|in less than|in at most|in no more than"
            rf"|no later than|not later than|at the latest by|at the latest at|by|before"
            rf"|at most|under|in) (?P<t>{_NUM} (?:{_TU})){_TRAIL}", timed("deadline", "by"))
        # release the protected spans so the clause parser sees their words
        for a, b in waits:
            for k in range(a, b):
                self.used[k] = False


class _Alias:
    """A regex match with some groups renamed (two spellings of one pattern)."""

    def __init__(self, m: re.Match[str], extra: dict[str, str | None]) -> None:
        self.m, self.extra = m, extra

    def group(self, name: str) -> str | None:
        return self.extra[name] if name in self.extra else self.m.group(name)

    def groupdict(self) -> dict[str, Any]:
        return {**self.m.groupdict(), **self.extra}

    def start(self, name: str) -> int:
        return self.m.start(name)

    def end(self, name: str) -> int:
        return self.m.end(name)


def _tok_at(starts: list[int], pos: int) -> int:
    lo, hi = 0, len(starts) - 1
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if starts[mid] <= pos:
            lo = mid
        else:
            hi = mid - 1
    return lo


# --------------------------------------------------------------------------------------------
# pass 3: clauses

_PICK_VERBS = ("pick", "grab", "grasp", "lift", "take", "collect", "fetch")
_PLACE_VERBS = ("put", "place", "set", "drop", "lay", "position", "move", "bring", "carry",
                "transfer", "take", "relocate", "deposit")
_PUSH_VERBS = ("push", "slide", "shove", "nudge", "drag")
_GRIPPER = ("the gripper", "the end effector", "the end - effector", "the hand", "your hand",
            "the arm", "the robot arm", "your arm", "the tool", "yourself")
_HOME = ("home position", "home pose", "home", "start position", "starting position",
         "start pose", "start")
_ORDERS = ("from bottom to top", "bottom to top", "from the bottom up", "from top to bottom",
           "top to bottom")
_SORT_WORDS = frozenset({
    "the", "all", "every", "each", "by", "colour", "color", "colours", "colors", "into", "in",
    "onto", "on", "to", "their", "its", "of", "same", "matching", "corresponding", "with", "that",
    "has", "have", "one", "ones", "where", "there", "is", "a", "an", "possible", "exists", "own",
    "respective", "according", "-", "coloured", "colored",
})
_PARTIAL = (("that", "have", "one"), ("that", "has", "one"), ("where", "there", "is", "one"),
            ("if", "there", "is", "one"), ("where", "possible"), ("if", "possible"),
            ("where", "one", "exists"), ("that", "have", "a", "match"),
            ("that", "has", "a", "match"))


_KNOWN_VERBS = frozenset(_PICK_VERBS + _PLACE_VERBS + _PUSH_VERBS + (
    "stack", "hover", "wait", "pause", "go", "return", "head", "come", "reach", "sort", "arrange",
    "organize", "organise", "group", "build", "make", "form", "construct", "stay", "hold",
    "remain", "sit", "drive", "get"))
_GERUNDS = {"putting": "put", "placing": "place", "moving": "move", "bringing": "bring",
            "carrying": "carry", "picking": "pick", "grabbing": "grab", "lifting": "lift",
            "pushing": "push", "sliding": "slide", "stacking": "stack", "hovering": "hover",
            "going": "go", "returning": "return", "setting": "set", "dropping": "drop",
            "taking": "take", "waiting": "wait"}
_VERBS_AFTER_AND = _KNOWN_VERBS
_BOUNDARY = (",", ".", ";", "!", "?", ":", "then", "and", "or", "if", "unless", "otherwise",
             "else", "finally", "afterwards", "lastly")
_SEP_PHRASES = (", and then", ", then", "and then", ", but", "but", "while you", "while",
                "as you", "when you", "after that", "after this", "afterwards",
                "and finally", "finally", "lastly", "next", "then", ", and", "and", ",", ":",
                "once done", "when done", "once that is done", "first", "firstly", "secondly",
                "thirdly", "subsequently")
_STRUCTURE = frozenset({
    "left", "right", "front", "back", "bottom", "top", "middle", "gripper", "end", "hand",
    "arm", "home", "start", "starting", "same", "other", "first", "whole", "entire", "robot",
    "tool", "base", "side", "order", "edge", "centre", "center"})


class _Parser:
    """Pass 3: a recursive-descent reader of the words left after pass 2."""

    def __init__(self, instruction: str, toks: list[Tok], used: list[bool],
                 items: dict[int, Item], vocab: Vocabulary, scene_listing: str) -> None:
        self.instruction = instruction
        self.vocab = vocab
        self.scene_listing = scene_listing
        keep = [k for k, t in enumerate(toks) if not used[k] and t.word not in FILLERS]
        self.toks = [toks[k] for k in keep]
        self.w = [t.word for t in self.toks]
        self.markers: list[tuple[int, Item]] = []
        for a, item in sorted(items.items()):
            self.markers.append((sum(1 for k in keep if k < a), item))
        self.i = 0
        self.clauses: list[Clause] = []
        self.unmapped: list[tuple[str, str]] = []  # (words, why)

    # --- words --------------------------------------------------------------------------
    def peek(self, k: int = 0) -> str | None:
        j = self.i + k
        return self.w[j] if j < len(self.w) else None

    def at(self, phrase: str) -> bool:
        seq = phrase.split()
        return self.w[self.i:self.i + len(seq)] == seq

    def take(self, *phrases: str) -> str | None:
        for p in phrases:
            if self.at(p):
                self.i += len(p.split())
                return p
        return None

    def text(self, a: int, b: int) -> str:
        if b <= a:
            return ""
        return self.instruction[self.toks[a].start:self.toks[b - 1].end]

    def end(self) -> bool:
        return self.i >= len(self.w)

    # --- pieces -------------------------------------------------------------------------
    def phrase(self, *, bare_colors: bool = False) -> Phrase | None:
        got = read_phrase(self.w, self.i, self.vocab, bare_colors=bare_colors)
        if got is None:
            self._unknown_noun()
            return None
        ph, j = got
        ph = Phrase(**{**ph.__dict__, "text": self.text(self.i, j)})
        self.i = j
        return ph

    def _unknown_noun(self) -> None:
        """A determiner + unknown noun ("the banana") names nothing: say what exists."""
        j = self.i
        if self.peek() not in ("the", "a", "an"):
            return
        j += 1
        while j < len(self.w) and (self.w[j] in COLORS or self.w[j] in SIZE_WORDS):
            j += 1
        if j < len(self.w) and self.w[j].isalpha() and self.w[j] not in _STRUCTURE:
            raise EntityReferenceError(
                f"'{self.text(self.i, j + 1)}' names nothing in the scene (no entity is called "
                f"a {self.w[j]!r}); the scene has: {self.scene_listing}; refer to one of them",
                phrase=self.text(self.i, j + 1))

    def phrases(self, *, bare_colors: bool = False) -> list[Phrase]:
        first = self.phrase(bare_colors=bare_colors)
        if first is None:
            return []
        out = [first]
        while True:
            save = self.i
            if not self.take(", and", "and", ","):
                break
            nxt = self.phrase(bare_colors=bare_colors)
            if nxt is None or self.peek() in _VERBS_AFTER_AND:
                self.i = save
                break
            out.append(nxt)
        return out

    def distance(self) -> float | None:
        w0, w1, w2 = self.peek(), self.peek(1), self.peek(2)
        if w0 is None or not q.is_number(w0) or w1 not in q.LENGTH_UNITS:
            return None
        if w1 == "in" and (w2 in ("the", "a", "an", "it", "them") or w2 in self.vocab.names):
            return None
        self.i += 2
        self.take("away")
        return q.length(float(w0), w1)

    def duration(self) -> float | None:
        w0, w1 = self.peek(), self.peek(1)
        if w0 is None or not q.is_number(w0) or w1 not in q.TIME_UNITS:
            return None
        self.i += 2
        return q.duration(float(w0), w1)

    def relation(self, *, gripper: bool = False) -> Relation | None:
        start = self.i
        d = self.distance()
        kind = None
        self.take("just", "directly")
        if self.peek() == "right" and self.peek(1) in ("next", "beside", "behind", "in", "above",
                                                        "on", "over", "between"):
            self.i += 1
        if self.take("to the left", "on the left", "to the left - hand side", "left", "leftward"):
            kind = "left"
            self.take("of", "from", "side of", "- hand side of")
        elif self.take("to the right", "on the right", "right", "rightward"):
            kind = "right"
            self.take("of", "from", "side of", "- hand side of")
        elif self.take("in front of", "to the front of", "before"):
            kind = "front"
        elif self.take("behind", "in back of", "at the back of", "to the back of"):
            kind = "behind"
        elif self.take("above", "over", "on top of", "onto", "on to", "on", "upon", "atop"):
            kind = "above" if self.w[self.i - 1] in ("above", "over") else "on"
        elif self.take("into", "inside of", "inside", "in"):
            kind = "in"
        elif self.take("next to", "beside", "alongside", "near", "close to", "by the side of",
                       "by"):
            kind = "next"
        elif self.take("between"):
            a = self.phrase()
            if a is None or not self.take("and"):
                self.i = start
                return None
            b = self.phrase()
            if b is None:
                self.i = start
                return None
            return Relation("between", (a, b), d, self.text(start, self.i))
        elif self.take("to", "at", "toward", "towards"):
            kind = "to"
        if kind is None or (d is not None and kind not in ("left", "right", "front", "behind",
                                                            "above")):
            self.i = start
            return None
        ref = self.phrase()
        if ref is None:
            self.i = start
            return None
        return Relation(kind, (ref,), d, self.text(start, self.i))

    def relations(self, **kw: Any) -> list[Relation]:
        first = self.relation(**kw)
        if first is None:
            return []
        out = [first]
        while self.at("or"):
            save = self.i
            self.i += 1
            nxt = self.relation(**kw)
            if nxt is None:
                a = self.i
                ph = self.phrase()
                if ph is None or self.peek() in _VERBS_AFTER_AND:
                    self.i = save
                    break
                nxt = Relation(out[-1].kind, (ph,), out[-1].distance, self.text(a, self.i))
            out.append(nxt)
        return out

    # --- clauses ------------------------------------------------------------------------
    def clause(self, previous: Clause | None) -> Any:
        self.take("can you", "could you", "would you", "i want you to", "go ahead and",
                  "make sure to", "try to", "you should", "first", "firstly", "then", "either")
        start = self.i
        negated = bool(self.take("do not", "never"))
        c = self._clause(self.i, previous)
        if c is None:
            return None
        if negated:
            for alt in ([c] if isinstance(c, Clause) else [a[0] for a in c.alternatives]):
                alt.negated = True
                alt.start = start
        step = c
        if isinstance(c, Clause):
            c.end = self.i
            c.text = self.text(start, self.i)
            self.clauses.append(c)
        return step

    def _clause(self, start: int, previous: Clause | None) -> Any:
        w = self.peek()
        if w in _GERUNDS:  # "while putting the red cube ..."
            w = self.w[self.i] = _GERUNDS[w]
        if w in ("build", "make", "form", "construct") and self.peek(1) in ("a", "the") \
                and self.peek(2) in ("tower", "stack", "pile"):
            self.i += 3
            return self._tower(start, None)
        if w == "stack":
            self.i += 1
            return self._stack(start)
        if w in ("sort", "arrange", "organize", "organise", "group") or (
            w in _PLACE_VERBS and self.peek(1) in ("every", "each", "all") and self._by_colour()
        ):
            self.i += 1
            return self._sort(start)
        if w == "wait" or w == "pause" or (w in ("stay", "hold", "remain", "sit")
                                           and self.peek(1) == "still"):
            self.i += 2 if self.peek(1) == "still" else 1
            self.take("for")
            self.take("at least", "about", "around", "roughly", "exactly")
            d = self.duration()
            if d is None:
                return self._fail(start)
            return Clause("wait", "", start, value=d)
        home = self._home(start)
        if home is not None:
            return home
        if w == "hover":
            self.i += 1
            d = self.distance()
            if not self.take("above", "over"):
                return self._fail(start)
            target = self.phrase()
            if target is None:
                return self._fail(start)
            if d is None and self.take("at a height of", "at"):
                d = self.distance()
                if d is None:
                    return self._fail(start, at=self.i)
            return Clause("hover", "", start, objects=(target,), value=d)
        if w in ("go", "move", "reach", "head", "bring") and (
            any(self.at(f"{w} {g}") for g in _GRIPPER)
            or self.peek(1) in ("to", "toward", "towards", "above", "over")
            or (self.peek(1) is not None and q.is_number(self.peek(1)))
        ):
            self.i += 1
            self.take(*_GRIPPER)
            return self._gripper(start)
        if w in _PUSH_VERBS:
            self.i += 1
            objs = self.phrases(bare_colors=True)
            rels = self.relations() if objs else []
            if not rels:
                return self._fail(start)
            return self._alternatives(start, "push", objs, rels)
        if w in _PICK_VERBS or w in _PLACE_VERBS:
            self.i += 1
            picky = w in _PICK_VERBS
            self.take("up", "down", "hold of")
            objs = self.phrases(bare_colors=True)
            if not objs:
                return self._fail(start)
            self.take("up", "down", "over")
            rels = self.relations() or self._resync()
            if rels:
                return self._alternatives(start, "place", objs, rels)
            if picky:
                return Clause("pick", "", start, objects=tuple(objs))
            return self._fail(start, f"'{self.text(start, self.i)}' does not say where to",
                              at=self.i)
        # no verb: reuse the last one ("..., then the red cube on the green cube")
        if previous is not None and previous.kind in ("place", "push", "stack"):
            objs = self.phrases(bare_colors=True)
            if objs:
                rels = self.relations()
                if rels:
                    kind = "push" if previous.kind == "push" else "place"
                    return self._alternatives(start, kind, objs, rels)
            self.i = start
        return self._fail(start)

    def _resync(self) -> list[Relation]:
        """Skip unknown words before a relation ("put the cube hastily in the bowl")."""
        here = self.i
        stop = here
        while stop < len(self.w) and self.w[stop] not in _BOUNDARY:
            stop += 1
        for k in range(here + 1, stop):
            self.i = k
            rels = self.relations()
            if rels and (self.end() or self.peek() in _BOUNDARY):
                self.unmapped.append((self.text(here, k), ""))
                return rels
        self.i = here
        return []

    def _home(self, start: int) -> Clause | None:
        w = self.peek()
        if w not in ("go", "return", "head", "come", "move", "drive", "get"):
            return None
        save = self.i
        self.i += 1
        self.take("back")
        self.take("to", "towards")
        self.take("the", "your", "its")
        if self.take(*_HOME):
            return Clause("home", "", start)
        if w == "return" and (self.end() or self.peek() in _BOUNDARY):
            self.i = save + 1
            return Clause("home", "", start)
        self.i = save
        return None

    def _gripper(self, start: int) -> Any:
        save = self.i
        self.take("to")
        d = self.distance()
        if self.take("above", "over"):
            target = self.phrase()
            if target is None:
                return self._fail(start)
            return Clause("hover", "", start, objects=(target,), value=d)
        self.i = save
        if d is not None:
            self.take("to")
        rels = self.relations(gripper=True)
        if not rels:
            target = self.phrase()
            if target is None:
                return self._fail(start)
            rels = [Relation("to", (target,), None, target.text)]
        alts = [Clause("hover" if r.kind == "above" else "move_to", "", start,
                       objects=r.refs if r.kind == "above" else (),
                       relation=None if r.kind == "above" else r, value=r.distance
                       if r.kind == "above" else None) for r in rels]
        return self._choice(start, alts, [r.text for r in rels])

    def _alternatives(self, start: int, kind: str, objs: list[Phrase],
                      rels: list[Relation]) -> Any:
        alts = [Clause(kind, "", start, objects=tuple(objs), relation=r) for r in rels]
        return self._choice(start, alts, [r.text for r in rels])

    def _choice(self, start: int, alts: list[Clause], labels: list[str]) -> Any:
        if len(alts) == 1:
            return alts[0]
        for a in alts:
            a.end = self.i
            a.text = self.text(start, self.i)
            self.clauses.append(a)
        return Choice(self.text(start, self.i), [[a] for a in alts], labels)

    def _stack(self, start: int) -> Any:
        first = self.phrase(bare_colors=True)
        if first is None:
            return self._fail(start)
        pool = None
        if first.plural or first.quantified:
            pool = first
            self.take("into a tower", "as a tower", "in a tower")
            if any(self.at(o) for o in _ORDERS) or self.at(":"):
                return self._tower(start, pool)
            if not self.take("with", ":", "so that"):
                return self._fail(start)
            first = self.phrase(bare_colors=True)
            if first is None:
                return self._fail(start)
        chain = [first]
        while self.take("on top of", "onto", "on to", "on", "above", "atop", "over"):
            nxt = self.phrase(bare_colors=True)
            if nxt is None:
                return self._fail(start)
            chain.append(nxt)
        if len(chain) < 2:
            return self._fail(start, f"'{self.text(start, self.i)}' does not say what to stack "
                              "it on")
        return Clause("stack", "", start, chain=tuple(chain), pool=pool)

    def _tower(self, start: int, pool: Phrase | None) -> Any:
        """A tower: items with 'at the bottom' / 'on top' tags, or an explicit order."""
        top_down = False
        save = self.i
        if self.take("of", "with", "from", "using"):
            ph = self.phrase()
            if ph is not None and (ph.plural or ph.quantified):
                pool = ph
            else:
                self.i = save
        order = self.take(*_ORDERS)
        if order and "top to" in order:
            top_down = True
        self.take(":", ",", "with")
        items: list[tuple[Phrase, str | None]] = []
        while True:
            ph = self.phrase(bare_colors=True)
            if ph is None:
                break
            tag = None
            if self.take("at the bottom", "on the bottom", "at the base", "as the base",
                         "first", "as the bottom"):
                tag = "bottom"
            elif self.take("on top", "at the top", "on the top", "last", "as the top"):
                tag = "top"
            elif self.take("in the middle", "in between", "next", "second"):
                tag = "middle"
            items.append((ph, tag))
            save = self.i
            self.take(", and then", ", then", "and then", ", and", ",", "then", "and",
                      "followed by", "next")
            self.take("on top of that", "on top of it", "above it", "above that", "on that")
            self.take(",")
            self.take("then", "and", "next")
            if read_phrase(self.w, self.i, self.vocab, bare_colors=True) is None:
                self.i = save
                break
        if len(items) < 2:
            return self._fail(start)
        inner = [t for _, t in items[1:-1]]
        if "top" in inner or "bottom" in inner:
            return self._fail(start, "'at the bottom' / 'on top' must name the first or last "
                              "object of the list")
        if items[0][1] == "top" or (items[-1][1] == "bottom"):
            top_down = True
        chain = [p for p, _ in items]
        if not top_down:
            chain.reverse()
        return Clause("stack", "", start, chain=tuple(chain), pool=pool)

    def _by_colour(self) -> bool:
        """Whether the words up to the next sentence end speak of colour (identity sorting)."""
        j = self.i
        while j < len(self.w) and self.w[j] not in _SENTENCE_END and self.w[j] not in (
                "then", "and"):
            if self.w[j] in ("colour", "color", "colours", "colors"):
                return True
            j += 1
        return False

    def _sort(self, start: int) -> Any:
        """Identity sorting: the first noun names the objects, the second the containers."""
        heads: list[str] = []
        words: list[str] = []
        while not self.end():
            w = self.peek()
            got = self.vocab.singular(w)
            if got is not None:
                heads.append(got[0])
            elif w == "if" and self.at("if there is one") or self.at("if possible"):
                pass
            elif w not in _SORT_WORDS:
                break
            words.append(w)
            self.i += 1
        if len(heads) > 2:
            return self._fail(start, "sorting takes one kind of object and one kind of "
                              "container", at=start)
        if not any(w in ("colour", "color", "colours", "colors") for w in words) or not heads:
            return self._fail(start, "sorting is by colour ('sort the cubes by colour into the "
                              "bowls', 'put every block in the bowl of its colour')")
        partial = any(tuple(words[k:k + len(p)]) == p for p in _PARTIAL for k in range(len(words)))
        return Clause("sort", "", start, sort_objects=heads[0],
                      sort_containers=heads[1] if len(heads) > 1 else None,
                      sort_partial=partial)

    def _fail(self, start: int, why: str = "", *, at: int | None = None) -> None:
        """Record unmapped words and skip to the next boundary.

        The words quoted are those from ``at`` (where a known verb's clause stopped making
        sense) to the boundary, or an unknown verb up to its object, or the whole clause.
        """
        j = start
        first_entity = None
        while j < len(self.w) and self.w[j] not in _BOUNDARY:
            if j > start and first_entity is None and \
                    read_phrase(self.w, j, self.vocab) is not None:
                first_entity = j
            j += 1
        a, b = start, j
        if at is not None and at < j:
            a = at
        elif start < len(self.w) and self.w[start] not in _KNOWN_VERBS and first_entity:
            b = first_entity
        if b <= a:
            a, b = start, max(j, start + 1)
        if b > len(self.w):  # nothing left: quote the dangling word before it ("... or")
            a, b = max(len(self.w) - 1, 0), len(self.w)
            why = why or "nothing follows it"
        self.unmapped.append((self.text(a, b), why))
        self.i = max(j, start + 1)

    # --- conditions -----------------------------------------------------------------------
    def condition(self) -> Condition | None:
        """``<entity> is [not] (on|in|empty|left of|right of|in front of|behind|within d of|
        near) <entity>``, or None (the caller reports the words)."""
        start = self.i
        self.take("there is", "there are")
        subj = self.phrase(bare_colors=True)
        if subj is None:
            return None
        self.take("is", "are", "sits", "lies", "stands", "rests", "was")
        negated = bool(self.take("not"))
        self.take("already", "currently", "still", "now")
        if self.take("empty"):
            return Condition(self.text(start, self.i), subj, "empty", negated=negated)
        if self.take("within"):
            d = self.distance()
            if d is None or not self.take("of", "from"):
                return None
            ref = self.phrase()
            if ref is None:
                return None
            return Condition(self.text(start, self.i), subj, "within", ref, d, negated)
        if self.take("near", "close to", "next to", "beside"):
            ref = self.phrase()
            return None if ref is None else Condition(
                self.text(start, self.i), subj, "near", ref, None, negated)
        rel = self.relation()
        if rel is None or rel.kind in ("between", "to") or (
                rel.distance is not None and rel.kind not in ("left", "right", "front", "behind")):
            return None
        kind = {"above": "on", "in": "on", "next": "near"}.get(rel.kind, rel.kind)
        return Condition(self.text(start, self.i), subj, kind, rel.refs[0], rel.distance, negated)

    # --- the sequence ----------------------------------------------------------------------
    def sequence(self, *, in_if: bool = False) -> list[Any]:
        """Steps (clauses, choices, conditionals) up to the end, or, inside an "if", up to the
        end of the sentence or its "otherwise"."""
        steps: list[Any] = []
        last: Clause | None = None
        separated = True
        while not self.end():
            w = self.peek()
            if w in _SENTENCE_END:
                if in_if:
                    return steps
                self.i += 1
                separated = True
                continue
            if in_if and w in ("otherwise", "else"):
                return steps
            if in_if and self.at("or else"):
                return steps
            if self.take(*_SEP_PHRASES):
                separated = True
                continue
            if w in ("if", "unless", "only") and (w != "only" or self.peek(1) == "if"):
                self.take("only")
                self.i += 1
                negate = w == "unless"
                cond_start = self.i
                cond = self.condition()
                if cond is None or not (self.end() or self.peek() in _BOUNDARY + ("otherwise",)):
                    self.i = cond_start
                    self._fail(cond_start, "a condition such as 'the mug is on the plate'")
                    continue
                if negate:
                    cond = Condition(cond.text, cond.subject, cond.kind, cond.ref, cond.distance,
                                     cond.negated, unless=True)
                body: list[Any] = []
                if separated or not steps:  # "if C, X" (or "X, if C." when nothing follows)
                    self.take(",")
                    self.take("then")
                    body = self.sequence(in_if=True)
                if not body:  # "X if C" / "X unless C": the clause before
                    if not steps:
                        self._fail(cond_start, "nothing to do under this condition")
                        continue
                    body = [steps.pop()]
                otherwise: list[Any] = []
                save = self.i
                self.take(",")
                if self.take("otherwise", "else", "or else"):
                    self.take(",")
                    otherwise = self.sequence(in_if=True)
                else:
                    self.i = save
                steps.append(Cond(cond, body, otherwise))
                separated = False
                continue
            if self.take("or"):
                self.take("else")
                alt = self.clause(last)
                if alt is None or not steps:
                    continue
                prev = steps.pop()
                if isinstance(prev, Choice):
                    prev.alternatives.append([alt])
                    prev.labels.append(getattr(alt, "text", ""))
                    steps.append(prev)
                else:
                    steps.append(Choice(f"{getattr(prev, 'text', '')} or "
                                        f"{getattr(alt, 'text', '')}", [[prev], [alt]],
                                        [getattr(prev, "text", ""), getattr(alt, "text", "")]))
                last = alt if isinstance(alt, Clause) else last
                separated = False
                continue
            step = self.clause(last)
            if step is not None:
                steps.append(step)
                last = step if isinstance(step, Clause) else (
                    step.alternatives[-1][-1] if isinstance(step, Choice) else last)
                separated = False
        return steps


# --------------------------------------------------------------------------------------------
# pass 4: grounding


@dataclass
class _State:
    """One build path: the subtasks so far and what the world looks like after them."""

    drafts: list[dict[str, Any]]
    held: str | None
    poses: dict[str, tuple[float, float, float]]
    ctx: Context
    skipped: list[str] = field(default_factory=list)

    def copy(self) -> _State:
        return _State(copy.deepcopy(self.drafts), self.held, dict(self.poses), self.ctx.copy(),
                      list(self.skipped))


def _name(entity: str) -> str:
    return "the " + entity.replace("_", " ")


def _annotate(steps: list[Any], note: str) -> list[Any]:
    out: list[Any] = []
    for s in steps:
        if isinstance(s, Clause):
            c = copy.copy(s)
            c.notes = s.notes + (note,)
            out.append(c)
        elif isinstance(s, Choice):
            out.append(Choice(s.text, [_annotate(a, note) for a in s.alternatives], s.labels))
        else:
            out.append(Cond(s.condition, _annotate(s.then, note), _annotate(s.otherwise, note)))
    return out


class _Builder:
    """Pass 4: grounds the parse tree in the scene, one path per choice of alternatives."""

    def __init__(self, request: PlanRequest, vocab: Vocabulary) -> None:
        self.request = request
        self.scene = request.scene
        self.catalog = request.catalog
        self.vocab = vocab
        self.rejection = ""

    # --- entities -----------------------------------------------------------------------
    def one(self, ph: Phrase, st: _State, ctx: Context | None = None) -> str:
        got = resolve(ph, self.scene, self.vocab, ctx or st.ctx)
        if len(got) != 1:
            raise EntityReferenceError(
                f"'{ph.text}' stands for {len(got)} entities ({', '.join(got)}) where one is "
                "needed; name one of them", phrase=ph.text, candidates=tuple(got))
        return got[0]

    def objects(self, phrases: Sequence[Phrase], st: _State) -> list[str]:
        names: list[str] = []
        for ph in phrases:
            for nm in resolve(ph, self.scene, self.vocab, st.ctx, plural_ok=True):
                ent = self.scene.get(nm)
                if ent.role is not Role.MANIPULATED:
                    movable = self.scene.with_role(Role.MANIPULATED)
                    raise EntityReferenceError(
                        f"'{ph.text}' is {nm} ({ent.role.value}), which the robot does not move; "
                        f"objects it can move: {listing(movable)}",
                        phrase=ph.text, candidates=tuple(e.name for e in movable))
                names.append(nm)
        st.ctx.note(names)
        return names

    # --- subtasks -------------------------------------------------------------------------
    def add(self, st: _State, skill: str, params: dict[str, Any], description: str) -> None:
        st.drafts.append({"skill": skill, "params": params, "constraints": [],
                          "description": description})

    def pick(self, st: _State, obj: str) -> None:
        self.add(st, "pick", {"object": obj}, f"pick up {_name(obj)}")
        st.held = obj

    def rest(self, st: _State, obj: str, xy: tuple[float, float], on: str | None) -> None:
        """Planned pose of ``obj`` after it is put down at ``xy`` (on ``on``, or the table)."""
        ent = self.scene.get(obj)
        base = self.scene.platform.table_height
        if on is not None:
            b = self.scene.get(on)
            base = st.poses[on][2] + 0.5 * b.geometry.height
        st.poses[obj] = (xy[0], xy[1], base + 0.5 * ent.geometry.height)
        if st.held == obj:
            st.held = None

    def side_gap(self, ref: str, obj: str | None) -> float:
        r_obj = self.scene.get(obj).geometry.radius if obj else self.scene.platform.ee_radius
        return self.scene.get(ref).geometry.radius + r_obj + _DEFAULT_GAP

    def offset(self, rel: Relation, st: _State, subject: str | None,
               ctx: Context | None = None) -> tuple[list[float], str, str]:
        """(offset, reference, words) for a left/right/front/behind/next/between relation.

        ``ctx``: the pronoun context from before the clause's own objects were named, so that
        "put the red cube in it" does not read "it" as the red cube.
        """
        ref = self.one(rel.refs[0], st, ctx)
        if ref == subject:
            raise EntityReferenceError(
                f"'{rel.text}' places {subject} relative to itself; name another entity",
                phrase=rel.refs[0].text, candidates=(ref,))
        if rel.kind == "between":
            other = self.one(rel.refs[1], st, ctx)
            a, b = st.poses[ref], st.poses[other]
            off = [(b[0] - a[0]) / 2, (b[1] - a[1]) / 2, 0.0]
            return off, ref, f"between {_name(ref)} and {_name(other)}"
        d = rel.distance if rel.distance is not None else self.side_gap(ref, subject)
        if rel.kind == "next":
            return self._next_to(ref, subject, d, st)
        axis = {"left": (-d, 0.0), "right": (d, 0.0), "front": (0.0, -d), "behind": (0.0, d)}
        dx, dy = axis[rel.kind]
        words = {"left": "left of", "right": "right of", "front": "in front of",
                 "behind": "behind"}[rel.kind]
        return [dx, dy, 0.0], ref, f"{q.metres_text(d)} {words} {_name(ref)}"

    def _next_to(self, ref: str, subject: str | None, d: float,
                 st: _State) -> tuple[list[float], str, str]:
        """'next to': the left or right side that keeps the target in the workspace, nearer
        to the object's current (planned) position; left first on a tie."""
        p = self.scene.platform
        r = st.poses[ref]
        here = st.poses[subject] if subject else p.home
        options = []
        for sign, word in ((-1.0, "left"), (1.0, "right")):
            x, y = r[0] + sign * d, r[1]
            inside = p.workspace_lo[0] <= x <= p.workspace_hi[0] and \
                p.workspace_lo[1] <= y <= p.workspace_hi[1]
            options.append((not inside, math.dist((x, y), here[:2]), sign, word))
        options.sort()
        bad, _, sign, word = options[0]
        if bad:
            raise PlannerError(
                f"there is no room next to {ref}: {q.metres_text(d)} to its left or right lies "
                "outside the workspace; say where instead (e.g. 'in front of')")
        words = (f"next to {_name(ref)} ({q.metres_text(d)} to its {word}, the side inside "
                 "the workspace nearer to it)")
        return [sign * d, 0.0, 0.0], ref, words

    def put(self, st: _State, clause: Clause, obj: str, ctx: Context) -> None:
        rel = clause.relation
        push = clause.kind == "push"
        verb = "push" if push else "put"
        if not push and st.held != obj:
            self.pick(st, obj)
        if rel.kind in ("on", "in", "above", "to"):
            if rel.kind == "above" and rel.distance is not None:
                raise FormalizationError(
                    f"cannot map '{rel.text}': objects are put down on something, not at a height "
                    "above it; use 'on', or 'hover ... above' for the gripper",
                    instruction=self.request.instruction, unmapped=(rel.text,))
            ref = self.one(rel.refs[0], st, ctx)
            if ref == obj:
                raise EntityReferenceError(
                    f"'{rel.text}' puts {obj} on itself; name another entity",
                    phrase=rel.refs[0].text, candidates=(ref,))
            role = self.scene.get(ref).role
            if role is Role.MANIPULATED and rel.kind == "to":
                off, ref, words = self._next_to(ref, obj, self.side_gap(ref, obj), st)
                self.goal(st, push, obj, ref, off, f"{verb} {_name(obj)} {words}")
                return
            if role is Role.MANIPULATED and rel.kind in ("on", "above") and not push:
                self.add(st, "stack", {"object": obj, "base": ref},
                         f"stack {_name(obj)} on {_name(ref)}")
                self.rest(st, obj, st.poses[ref][:2], ref)
                return
            prep = "in" if rel.kind == "in" or role is Role.GOAL_REGION else "on"
            self.goal(st, push, obj, ref, [0.0, 0.0, 0.0], f"{verb} {_name(obj)} {prep} "
                      f"{_name(ref)}", on=ref if role is not Role.OBSTACLE else None)
            return
        off, ref, words = self.offset(rel, st, obj, ctx)
        self.goal(st, push, obj, ref, off, f"{verb} {_name(obj)} {words}")

    def inside(self, ref: str, off: Sequence[float], words: str) -> None:
        """Raise when ``ref`` + ``off`` (table plane) leaves the workspace, as validation would."""
        p = self.scene.platform
        r = self.scene.get(ref).position
        x, y = r[0] + off[0], r[1] + off[1]
        if not (p.workspace_lo[0] <= x <= p.workspace_hi[0]
                and p.workspace_lo[1] <= y <= p.workspace_hi[1]):
            raise PlannerError(
                f"'{words}' is at ({x:.3f}, {y:.3f}) m, outside the workspace (x "
                f"{p.workspace_lo[0]:g}..{p.workspace_hi[0]:g}, y {p.workspace_lo[1]:g}.."
                f"{p.workspace_hi[1]:g} m); choose a smaller distance or another side")

    def goal(self, st: _State, push: bool, obj: str, ref: str, off: list[float],
             description: str, on: str | None = None) -> None:
        self.inside(ref, off, description)
        params: dict[str, Any] = {"object": obj, "reference": ref}
        if any(off):
            params["offset"] = [float(x) for x in off]
        self.add(st, "push" if push else "place", params, description)
        r = st.poses[ref]
        self.rest(st, obj, (r[0] + off[0], r[1] + off[1]), on if not any(off) else None)

    def stack_chain(self, st: _State, clause: Clause) -> None:
        pool = None
        if clause.pool is not None:
            pool = [self.scene.get(n) for n in
                    resolve(clause.pool, self.scene, self.vocab, st.ctx, plural_ok=True)]
        names = []
        for p in clause.chain:
            got = resolve(p, self.scene, self.vocab, st.ctx,
                          pool=pool if p.head is None and p.name is None and p.pronoun is None
                          else None)
            if len(got) != 1:
                raise EntityReferenceError(
                    f"'{p.text}' in '{clause.text}' stands for {len(got)} objects "
                    f"({', '.join(got)}); a stack names one object per level",
                    phrase=p.text, candidates=tuple(got))
            names.append(got[0])
        if len(set(names)) != len(names):
            raise EntityReferenceError(
                f"'{clause.text}' names one object twice ({', '.join(names)}); a tower needs "
                "different objects", phrase=clause.text, candidates=tuple(names))
        for k in range(len(names) - 2, -1, -1):
            obj, base = names[k], names[k + 1]
            ent = self.scene.get(obj)
            if ent.role is not Role.MANIPULATED:
                raise EntityReferenceError(
                    f"'{clause.text}': {obj} ({ent.role.value}) cannot be stacked on something",
                    phrase=clause.text, candidates=(obj,))
            if st.held != obj:
                self.pick(st, obj)
            self.add(st, "stack", {"object": obj, "base": base},
                     f"stack {_name(obj)} on {_name(base)}")
            self.rest(st, obj, st.poses[base][:2], base)
        st.ctx.note(names[:1])

    def sort(self, st: _State, clause: Clause) -> None:
        cats = self.vocab.nouns.get(clause.sort_objects or "", ())
        objs = [e for e in self.scene.entities if e.role is Role.MANIPULATED
                and (e.label.category in cats or clause.sort_objects in ("object", "thing",
                                                                         "item"))]
        if clause.sort_containers and clause.sort_containers in self.vocab.nouns:
            ccats = self.vocab.nouns[clause.sort_containers]
            containers = [e for e in self.scene.entities if e.label.category in ccats]
        else:
            containers = [e for e in self.scene.entities
                          if e.role in (Role.SUPPORT, Role.GOAL_REGION)]
        if not objs:
            raise EntityReferenceError(
                f"'{clause.text}': the scene has no {clause.sort_objects}s to sort",
                phrase=clause.text)
        missing, done = [], []
        for e in objs:
            same = [c for c in containers if c.label.color and e.label.color
                    and c.label.color == e.label.color]
            if len(same) > 1:
                raise EntityReferenceError(
                    f"'{clause.text}': {e.name} has several {e.label.color} containers: "
                    f"{listing(same)}; say which one", phrase=clause.text,
                    candidates=tuple(c.name for c in same))
            if not same:
                missing.append(e)
                continue
            c = same[0]
            if st.held != e.name:
                self.pick(st, e.name)
            prep = "on" if c.label.category == "plate" else "in"
            self.add(st, "place", {"object": e.name, "reference": c.name},
                     f"put {_name(e.name)} {prep} {_name(c.name)} (same colour, "
                     f"{e.label.color})")
            self.rest(st, e.name, st.poses[c.name][:2], c.name)
            done.append(e.name)
        if missing and not clause.sort_partial:
            kinds = ", ".join(f"{c.name} ({c.label.color})" for c in containers)
            raise EntityReferenceError(
                f"'{clause.text}': no container has the colour of "
                + ", ".join(f"{e.name} ({e.label.color})" for e in missing)
                + f"; the containers are: {kinds}; add 'that have one' to sort only the others",
                phrase=clause.text, candidates=tuple(e.name for e in missing))
        st.ctx.note(done)

    def realize(self, clause: Clause, st: _State) -> None:
        before = len(st.drafts)
        k = clause.kind
        if k == "pick":
            names = self.objects(clause.objects, st)
            if len(names) > 1:
                raise FormalizationError(
                    f"'{clause.text}' picks up {len(names)} objects at once; the gripper holds "
                    "one: say where each goes (e.g. 'put them in the tray')",
                    instruction=self.request.instruction, unmapped=(clause.text,))
            self.pick(st, names[0])
        elif k in ("place", "push"):
            ctx = st.ctx.copy()
            for obj in self.objects(clause.objects, st):
                self.put(st, clause, obj, ctx)
        elif k == "stack":
            self.stack_chain(st, clause)
        elif k == "sort":
            self.sort(st, clause)
        elif k == "hover":
            target = self.one(clause.objects[0], st)
            st.ctx.note([target])
            params: dict[str, Any] = {"target": target}
            words = "above"
            if clause.value is not None:
                params["height"] = clause.value
                words = f"{q.metres_text(clause.value)} above"
            self.add(st, "hover", params, f"hover {words} {_name(target)}")
        elif k == "move_to":
            rel = clause.relation
            if rel.kind in ("to", "on", "in"):
                target = self.one(rel.refs[0], st)
                self.add(st, "move_to", {"target": target}, f"move the gripper to {_name(target)}")
            else:
                off, target, words = self.offset(rel, st, None)
                self.inside(target, off, f"move the gripper {words}")
                self.add(st, "move_to", {"target": target, "offset": off},
                         f"move the gripper {words}")
            st.ctx.note([target])
        elif k == "wait":
            self.add(st, "wait", {"duration": clause.value}, f"wait {q.seconds_text(clause.value)}")
        elif k == "home":
            self.add(st, "go_home", {}, "return to the home position")
        new = st.drafts[before:]
        items = clause.items
        if clause.negated:
            items = [_negate(item, clause, self.request.instruction) for item in items]
            if not any(i.kind == "not_before" for i in items):
                raise FormalizationError(
                    f"cannot map the 'not' in '{clause.text}': a negated action is understood "
                    "only with a time ('don't put it down before 3 s'); use 'avoid' for places",
                    instruction=self.request.instruction, unmapped=(clause.text.split()[0],))
        if not new:
            raise FormalizationError(
                f"'{clause.text}' leaves nothing to do", instruction=self.request.instruction,
                unmapped=(clause.text,))
        for item in items:
            self.attach(item, new, st)
        if clause.notes:
            for d in new:
                d["description"] += " (" + "; ".join(clause.notes) + ")"

    def attach(self, item: Item, new: list[dict[str, Any]], st: _State) -> None:
        c = self.constraint(item, st)
        targets = [new[-1]] if item.timing else new
        ok = [d for d in targets if item.kind in self.catalog.get(d["skill"]).constraints]
        if not ok:
            raise FormalizationError(
                f"'{item.text}' cannot apply to '{new[-1]['description']}': skill "
                f"{new[-1]['skill']!r} does not take a {item.kind} constraint",
                instruction=self.request.instruction, unmapped=(item.text,))
        for d in ok:
            clash = [x for x in d["constraints"] if x["kind"] == item.kind and item.kind in (
                "time_window", "deadline", "not_before", "hold_for")]
            if clash:
                raise FormalizationError(
                    f"'{clash[0]['text']}' and '{item.text}' both set the {item.kind} of "
                    f"'{d['description']}'; say it once",
                    instruction=self.request.instruction, unmapped=(item.text,))
            d["constraints"].append(dict(c))

    def constraint(self, item: Item, st: _State) -> dict[str, Any]:
        out: dict[str, Any] = {"kind": item.kind, **item.values, "text": item.text}
        if item.kind in ("avoid", "safe_height") and item.phrases:
            names: list[str] = []
            for ph in item.phrases:
                if ph.head == "obstacle" and ph.colors == () and ph.size is None:
                    if not self.scene.with_role(Role.OBSTACLE):
                        raise EntityReferenceError(
                            f"'{ph.text}': the scene has no obstacles; name what to avoid: "
                            f"{listing(self.scene.entities)}", phrase=ph.text)
                    names.append("obstacle")
                    continue
                for nm in resolve(ph, self.scene, self.vocab, st.ctx, plural_ok=True):
                    if nm not in names:
                        names.append(nm)
            out["applies_to"] = names
        return out

    # --- conditions -----------------------------------------------------------------------
    def holds(self, cond: Condition, st: _State) -> tuple[bool, str]:
        """Evaluate ``cond`` on the planned poses (the scene as the earlier subtasks leave it).

        Tests (table plane = x, y; an object in the gripper rests on nothing):

        * ``A on/in B``: A's centre lies inside B's footprint circle and A's bottom is no lower
          than B's bottom minus 5 mm;
        * ``B empty``: no manipulated object is on/in B;
        * ``A left of / right of B``: A's x is below / above B's x by at least the distance
          given (0 without one); ``in front of`` / ``behind``: the same on y;
        * ``A within d of B``: the centres are at most d apart;
        * ``A near B``: the footprint circles are at most 5 cm apart.
        """
        a = self.one(cond.subject, st)
        st.ctx.note([a])
        if cond.kind == "empty":
            inside = [e.name for e in self.scene.entities if e.role is Role.MANIPULATED
                      and e.name != a and self._on(e.name, a, st)]
            ok = not inside
            why = f"{a} holds {', '.join(inside)}" if inside else f"nothing rests on/in {a}"
        else:
            b = self.one(cond.ref, st)
            if a == b:
                raise EntityReferenceError(
                    f"'{cond.text}' compares {a} with itself; name two different entities",
                    phrase=cond.ref.text, candidates=(a,))
            pa, pb = st.poses[a], st.poses[b]
            dist = math.dist(pa[:2], pb[:2])
            if cond.kind == "on":
                ok = self._on(a, b, st)
                why = (f"{a}'s centre is {dist:.3f} m from {b}'s (footprint radius "
                       f"{self.scene.get(b).geometry.radius:.3f} m)"
                       + (f"; {a} is in the gripper" if st.held == a else ""))
            elif cond.kind in ("left", "right", "front", "behind"):
                axis = 0 if cond.kind in ("left", "right") else 1
                sign = -1.0 if cond.kind in ("left", "front") else 1.0
                gap = sign * (pa[axis] - pb[axis])
                ok = gap >= (cond.distance or 0.0) and (cond.distance is not None or gap > 0)
                why = f"{a} is {gap:+.3f} m {cond.kind} of {b} along {'xy'[axis]}"
            elif cond.kind == "within":
                ok = dist <= cond.distance
                why = f"{a} is {dist:.3f} m from {b}"
            else:  # near
                gap = dist - self.scene.get(a).geometry.radius - self.scene.get(b).geometry.radius
                ok = gap <= 0.05
                why = f"{a} and {b} are {max(gap, 0.0):.3f} m apart"
        return (not ok if cond.negated else ok), why

    def _on(self, a: str, b: str, st: _State) -> bool:
        if st.held == a:
            return False
        pa, pb = st.poses[a], st.poses[b]
        ea, eb = self.scene.get(a), self.scene.get(b)
        bottom_a = pa[2] - 0.5 * ea.geometry.height
        bottom_b = pb[2] - 0.5 * eb.geometry.height
        return math.dist(pa[:2], pb[:2]) <= eb.geometry.radius and bottom_a >= bottom_b - 0.005

    # --- paths ------------------------------------------------------------------------------
    def expand(self, steps: list[Any], st: _State) -> Iterator[_State]:
        """Every complete build of ``steps`` from ``st``, alternatives in stated order."""
        if not steps:
            yield st
            return
        head, rest = steps[0], steps[1:]
        if isinstance(head, Clause):
            st2 = st.copy()
            self.realize(head, st2)
            yield from self.expand(rest, st2)
        elif isinstance(head, Choice):
            rejected: list[str] = []
            n = len(head.alternatives)
            for k, alt in enumerate(head.alternatives):
                note = f"'{head.labels[k]}' chosen, alternative {k + 1} of {n} in '{head.text}'"
                if rejected:
                    note += "; rejected " + "; ".join(rejected)
                yield from self.expand(_annotate(alt, note) + rest, st)
                rejected.append(f"'{head.labels[k]}' ({self.rejection})")
        else:
            st2 = st.copy()
            cond = head.condition
            truth, why = self.holds(cond, st2)
            run = truth != cond.unless
            branch = head.then if run else head.otherwise
            word = "unless" if cond.unless else "if"
            fact = f"'{cond.text}' is {'true' if truth else 'false'} ({why})"
            if run:
                note = f"done because {fact}"
            elif branch:
                note = f"the 'otherwise' branch, because {fact}"
            else:
                st2.skipped.append(f"{fact}, so the clause under '{word}' is skipped")
            steps_now = (_annotate(branch, note) if branch else []) + rest
            yield from self.expand(steps_now, st2)


# --------------------------------------------------------------------------------------------
# the planner


class RuleBasedPlanner:
    """The offline formalizer (see the module docstring): deterministic, no network.

    Args:
        name: the planner's name (``make_planner("rules")``).
        max_alternatives: most complete plans tried when "or" offers alternatives.
    """

    def __init__(self, name: str = "rules", *, max_alternatives: int = 64) -> None:
        self.name = name
        self.max_alternatives = max_alternatives

    def plan(self, request: PlanRequest) -> TaskSpec:
        """Formalize ``request.instruction`` (or repair after a recall with feedback).

        Raises:
            FormalizationError: words that map to nothing (quoted in the message and listed in
                ``unmapped``).
            EntityReferenceError: a reference that matches no entity, or several.
            PlannerError: conditions leave nothing to do, no alternative is consistent, or the
                spec fails validation (a bug).
        """
        if request.recall is not None and request.recall.feedback is not None:
            from stepstl.planner.repair import repair

            return repair(request)
        return formalize(request, max_alternatives=self.max_alternatives)


def formalize(request: PlanRequest, *, max_alternatives: int = 64) -> TaskSpec:
    """The task spec of ``request.instruction`` in ``request.scene`` (see :class:`RuleBasedPlanner`)."""
    text = request.instruction
    scene = request.scene
    vocab = Vocabulary.of(scene)
    toks = tokenize(text)
    ex = _Extractor(toks, text, vocab)
    ex.run()
    parser = _Parser(text, toks, ex.used, ex.items, vocab, listing(scene.entities))
    steps = parser.sequence()
    if parser.unmapped:
        raise FormalizationError(
            "could not map " + ", ".join(f"'{u}'" + (f" ({why})" if why else "")
                                         for u, why in parser.unmapped)
            + f" in {text!r}. I understand {UNDERSTOOD}",
            instruction=text, unmapped=tuple(u for u, _ in parser.unmapped))
    if not parser.clauses:
        raise FormalizationError(
            f"no action found in {text!r}; I understand {UNDERSTOOD}", instruction=text,
            unmapped=(text,))
    globals_ = _scope(parser)
    builder = _Builder(request, vocab)
    start = _State([], None, {e.name: e.position for e in scene.entities}, Context())
    gl = [builder.constraint(item, start.copy()) for item in globals_]
    has_choice = _has_choice(steps)
    tried: list[str] = []
    for n, st in enumerate(builder.expand(steps, start)):
        if n >= max_alternatives:
            break
        if not st.drafts:
            raise PlannerError(
                f"nothing to do for {text!r}: " + "; ".join(st.skipped)
                + ". Change the instruction or the scene")
        for item in globals_:
            if not any(item.kind in request.catalog.get(d["skill"]).constraints
                       for d in st.drafts):
                raise FormalizationError(
                    f"'{item.text}' cannot apply to any step of {text!r}: no skill used there "
                    f"({', '.join(sorted({d['skill'] for d in st.drafts}))}) takes a {item.kind} "
                    "constraint", instruction=text, unmapped=(item.text,))
        spec = _spec(text, st, gl)
        issues = validate(spec, request.catalog, scene)
        if issues:
            raise PlannerError(
                f"the rule-based planner built an invalid spec for {text!r} (a bug); issues:\n"
                + "\n".join(str(i) for i in issues))
        if not has_choice:
            return spec
        problem = _consistency(spec, request)
        if problem is None:
            log.debug("alternative %d of %r is consistent", n + 1, text)
            return spec
        log.debug("alternative %d of %r rejected: %s", n + 1, text, problem)
        builder.rejection = problem
        tried.append(problem)
    raise PlannerError(
        f"no alternative of {text!r} gives a consistent plan: " + "; ".join(tried)
        + ". Relax the constraints or offer another alternative")


def _consistency(spec: TaskSpec, request: PlanRequest) -> str | None:
    from stepstl.compiler import check_consistency, compile_plan
    from stepstl.errors import SpecError

    try:
        plan = compile_plan(spec, request.catalog, request.scene)
    except SpecError as exc:
        return str(exc).splitlines()[0]
    issues = check_consistency(plan, request.scene)
    if not issues:
        return None
    return f"{issues[0].code}: {issues[0].message}"


def _negate(item: Item, clause: Clause, instruction: str) -> Item:
    """'don't ... before 3 s' / 'don't ... until 3 s': a deadline phrase becomes an earliest time."""
    if item.kind == "deadline" and item.text.split()[0].lower() in ("before", "until", "by"):
        return Item("not_before", {"after": item.values["by"]}, (), item.text)
    return item


def _has_choice(steps: list[Any]) -> bool:
    for s in steps:
        if isinstance(s, Choice):
            return True
        if isinstance(s, Cond) and (_has_choice(s.then) or _has_choice(s.otherwise)):
            return True
    return False


def _spec(text: str, st: _State, globals_: list[dict[str, Any]]) -> TaskSpec:
    return TaskSpec.model_validate({
        "instruction": text,
        "subtasks": [dict(d) for d in st.drafts],
        "constraints": [dict(g) for g in globals_],
    })


def _scope(parser: _Parser) -> list[Item]:
    """Attach each constraint marker to a clause or to the spec (module docstring, Scope)."""
    clauses = sorted(parser.clauses, key=lambda c: (c.start, c.end))
    globals_: list[Item] = []
    single = len({(c.start, c.end) for c in clauses}) == 1
    first_start = min(c.start for c in clauses)
    last_end = max(c.end for c in clauses)
    for j, item in parser.markers:
        owners = [c for c in clauses if c.start < j <= c.end]
        leading = not owners and j <= first_start
        trailing = not owners and j > last_end
        if not item.timing and (item.forced_global or single or leading or trailing):
            globals_.append(item)
            continue
        if not owners:
            if leading:
                goal = [c for c in clauses if c.kind != "pick"] or clauses
                span = (goal[0].start, goal[0].end)
            else:
                span = max(((c.start, c.end) for c in clauses if c.end < j), default=(
                    clauses[0].start, clauses[0].end), key=lambda s: s[1])
            owners = [c for c in clauses if (c.start, c.end) == span]
        else:
            inner = max(c.start for c in owners)
            owners = [c for c in owners if c.start == inner]
        for c in owners:
            c.items.append(item)
    return globals_


__all__ = ["UNDERSTOOD", "RuleBasedPlanner", "formalize", "tokenize"]
