"""Pass 2 of the formalizer: constraint phrases (avoid, clearance, speed, timing) found by
regular patterns over the word string; each phrase becomes an :class:`~.tree.Item` and its words
are masked so the clause parser does not see them."""

from __future__ import annotations

import bisect
import itertools
import re
from collections.abc import Iterator, Sequence
from typing import Any

from stepstl.errors import FormalizationError
from stepstl.planner import quantities as q
from stepstl.planner.lexicon import COLORS, SIZE_WORDS, Phrase, Vocabulary, read_phrase
from stepstl.planner.rules.tokens import Tok
from stepstl.planner.rules.tree import Item


def _alt(words: Sequence[str]) -> str:
    return "|".join(re.escape(w) for w in sorted(set(words), key=len, reverse=True))


_NUM = r"\d+(?:\.\d+)?"
_LU = _alt(q.LENGTH_UNITS)
_TU = _alt(q.TIME_UNITS)
_SU = _alt(q.SPEED_UNITS)
_TRAIL = (r"(?: (?:from now|from the start|after the start|after starting|have passed|has passed"
          r"|have elapsed|has elapsed|into the task|at the latest|or less|or sooner|or more"
          r"|or later|in total|of the start|of starting|are up|is up|are over|is over|have gone by"
          r"|has gone by|go by|goes by))?")
#: "at t=3", "at 4 seconds": the completion happens within this many seconds of the time named.
AT_TOLERANCE = 0.5
_ANCHOR = (r"(?:from now|from the start|after the start|after starting|into the task"
           r"|after you start|of the start|of starting)")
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


SLOW = 0.1  # m/s for "slowly"


class Extractor:
    """Pass 2 over the word string; consumed words are masked with ``#``."""

    def __init__(self, toks: list[Tok], instruction: str, vocab: Vocabulary) -> None:
        self.toks = toks
        self.instruction = instruction
        self.vocab = vocab
        self.used = [False] * len(toks)
        self.words = [t.word for t in toks]
        self.masked = list(self.words)
        self.starts = list(itertools.accumulate((len(w) + 1 for w in self.words[:-1]),
                                                initial=0))
        self.items: dict[int, Item] = {}  # first token index -> item
        heads: set[str] = set()
        for noun in list(vocab.nouns) + ["object", "thing", "item", "obstacle"]:
            heads |= {noun, noun + "s", noun + "es"}
        adj = _alt(sorted(COLORS) + sorted(SIZE_WORDS) + ["other"])
        hd = _alt(sorted(heads))
        names = _alt(sorted(vocab.names))
        one = (rf"(?:the )?(?:{_alt(SIZE_WORDS)}) of the (?:\w+ )?(?:{hd})"
               rf"|(?:(?:the|a|an|any|all the|all|both|every|each) )?(?:(?:{adj}) )*(?:{hd})"
               rf"|(?:the )?(?:{names})|it|them")
        self.ents = rf"(?:{one})(?:(?: ,(?: and| or)?| and| or) (?:{one}))*"
        self.one_entity = one

    def text_of(self, a: int, b: int) -> str:
        return self.instruction[self.toks[a].start:self.toks[b - 1].end]

    def _string(self) -> tuple[str, list[int]]:
        """The words joined by spaces, used ones masked with as many ``#`` (so that masking
        never moves a position), and where each word starts."""
        return " ".join(self.masked), self.starts

    def _find(self, pattern: str) -> Iterator[tuple[re.Match[str], int, int, list[int]]]:
        """Each leftmost match of ``pattern`` over the unmasked words, left to right.

        The caller masks what it consumes (inside the match) before asking for the next one;
        the search goes on after the match, so a pass over n words with k matches costs
        O(n + k * match) rather than O(k * n).
        """
        rx = re.compile(rf"(?<!\S)(?:{pattern})(?!\S)")
        s, starts = self._string()
        pos = 0
        while True:
            m = rx.search(s, pos)
            if m is None:
                return
            a = tok_at(starts, m.start())
            b = tok_at(starts, m.end() - 1) + 1
            yield m, a, b, starts
            pos = m.end()  # what the caller masked lies before pos: no need to patch s

    def _span(self, m: re.Match[str], group: str, starts: list[int]) -> tuple[int, int] | None:
        if m.group(group) is None:
            return None
        return tok_at(starts, m.start(group)), tok_at(starts, m.end(group) - 1) + 1

    def protect(self, a: int, b: int, used: bool = True) -> None:
        for k in range(a, b):
            self.used[k] = used
            self.masked[k] = "#" * len(self.words[k]) if used else self.words[k]

    def consume(self, pattern: str, make) -> None:
        for m, a, b, starts in self._find(pattern):
            item = make(m, starts, self.text_of(a, b))
            self.protect(a, b)
            self.items[a] = item

    def phrases(self, m: re.Match[str], group: str, starts: list[int]) -> tuple[Phrase, ...]:
        span = self._span(m, group, starts)
        if span is None:
            return ()
        words = self.words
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
        wait = (rf"(?:wait|pause|stay still|hold still|remain still|sit still|stop)"
                rf"(?: for| until| till)?"
                rf"(?: at least| about| around| roughly| exactly)? {_NUM} (?:{_TU})")
        waits = []
        for _m, a, b, _starts in self._find(wait):
            self.protect(a, b)
            waits.append((a, b))
        ents = self.ents
        one_entity = self.one_entity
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
            rf"(?P<m2>{_NUM} (?:{_LU})) (?:away )?from (?P<ents>{ents}){sc2}", avoid)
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
            lambda m, st, t: safe(Alias(m, {"c": m.group("c") or m.group("c2")}), st, t))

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
                                  {"max_speed": SLOW / 2 if m.group("very") else SLOW},
                                  (), t, fglob(m)))

        def height(kind):
            def make(m, starts, text):
                v, u = num(m.group("h"))
                return Item(kind, {"height": q.length(v, u)}, (), text, fglob(m))
            return make

        lift = (r"(?:lift|lifting|lifts|raise|raising|raises|carry|carrying|move|moving|bring"
                r"|bringing|take|taking|go|goes|going|get|gets|getting|rise|rises|rising)")
        self.consume(
            rf"{sc}{pre}(?:(?:it |they |that it |that they )?(?:never|do not|does not|not"
            rf"|without) {lift}(?: it| them)? (?:any )?"
            rf"(?:higher than|more than|above|over)"
            rf"|(?:keep|keeping|hold|holding)(?: it| them)? (?:below|under|lower than|no higher "
            rf"than|at most)|(?:staying|stay|remaining|remain) (?:below|under|lower than)"
            rf"|no higher than|at a height of at most|(?:and )?never (?:higher than|above)"
            rf"|(?:and )?never more than) (?P<h>{_NUM} (?:{_LU}))"
            rf"(?: (?:high|above the table|off the table|in height|up))?{sc2}",
            height("max_height"))
        self.consume(
            rf"{sc}{pre}(?:at most|no more than|not more than) (?P<h>{_NUM} (?:{_LU})) "
            rf"(?:high|above the table|off the table|in height){sc2}", height("max_height"))
        self.consume(
            rf"{sc}{pre}(?:(?:it|they) (?:is|are|gets|get|will be) )?(?:{lift}|lifted|raised"
            rf"|carried)(?: it| them)? (?:up )?(?:by )?(?:at least|a minimum of|no less than"
            rf"|not less than) (?P<h>{_NUM} (?:{_LU}))"
            rf"(?: (?:high|above the table|off the table|up|into the air))?"
            rf"(?: (?:on the way|along the way|on its way|in transit|while carrying it"
            rf"|during the carry))?{sc2}",
            height("min_lift"))

        def band(m, starts, text):
            lo = hi = None
            g = m.groupdict()
            if g.get("lo"):
                v, u = num(m.group("lo"))
                lo = q.length(v, u)
            if g.get("hi"):
                v, u = num(m.group("hi"))
                hi = q.length(v, u)
            if g.get("a"):
                u = m.group("u")
                lo, hi = q.length(float(m.group("a")), u), q.length(float(m.group("b")), u)
            return Item("distance_band", {"min": lo, "max": hi},
                        self.phrases(m, "ents", starts), text)

        one_ent = rf"(?P<ents>{one_entity})"
        # not in a condition ("if the mug is within 30 cm of the stove")
        lead = (r"(?<!is )(?<!are )(?<!not )"
                r"(?:(?:but|and|while|ending|ending up|ends up|so that it is|so it is) )?")
        self.consume(
            rf"{lead}(?:no closer than|not closer than|no nearer than|at least) "
            rf"(?P<lo>{_NUM} (?:{_LU})) (?:away )?(?:to|from) {one_ent}", band)
        self.consume(
            rf"{lead}(?:no farther than|no further than|not farther than|not further than"
            rf"|at most|no more than|within) (?P<hi>{_NUM} (?:{_LU})) (?:away )?(?:from|of) "
            rf"{one_ent}", band)
        self.consume(
            rf"{lead}between (?P<a>{_NUM}) (?:and|to) (?P<b>{_NUM}) (?P<u>{_LU}) (?:away )?from "
            rf"{one_ent}", band)

        def region(m, starts, text):
            def axis(a: str) -> list[float | None] | None:
                if not m.groupdict().get(a + "lo"):
                    return None
                u = m.group(a + "u")
                lo = float(m.group(a + "lo")) * (-1 if m.group(a + "nlo") else 1)
                hi = float(m.group(a + "hi")) * (-1 if m.group(a + "nhi") else 1)
                return [q.length(lo, u), q.length(hi, u)]
            return Item("region", {"x": axis("x"), "y": axis("y")}, (), text)

        def rng(a: str) -> str:
            return (rf"{a} (?:between|from|in) (?P<{a}nlo>- )?(?P<{a}lo>{_NUM})(?: (?:{_LU}))? "
                    rf"(?:and|to|-) (?P<{a}nhi>- )?(?P<{a}hi>{_NUM}) (?P<{a}u>{_LU})")

        lead = (r"(?:(?:with|keeping it|keeping|so that|where|somewhere with|in the region"
                r"|inside the region|within the region|at) (?:its )?)?")
        self.consume(rf"{lead}{rng('x')}(?: and (?:with |its )?{rng('y')})?", region)
        self.consume(rf"{lead}{rng('y')}", region)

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
        self.consume(  # "3 to 6 s from now", "5-8 s into the task"
            rf"(?P<a>{_NUM})(?: (?:{_TU}))? (?:to|-) (?P<b>{_NUM}) (?P<u>{_TU}) {_ANCHOR}", window)

        def timed(kind, key):
            def make(m, starts, text):
                v, u = num(m.group("t"))
                return Item(kind, {key: q.duration(v, u)}, (), text)
            return make

        def at(m, starts, text):
            g = m.groupdict()
            t = q.duration(float(g["t"]), g["u"])
            return Item("time_window", {"start": max(t - AT_TOLERANCE, 0.0),
                                        "end": t + AT_TOLERANCE}, (), text)

        self.consume(  # "at t=3" (tokens: "at 3 s"), "at 4 seconds", "at the 5 s mark"
            rf"(?:exactly |precisely |right )?at (?:exactly |precisely )?(?:the )?(?P<t>{_NUM}) "
            rf"(?P<u>{_TU})(?: mark)?(?: {_ANCHOR})?", at)
        self.consume(  # "5 seconds from now" with no preposition before it: a point in time
            r"(?<!within )(?<!in )(?<!by )(?<!before )(?<!after )(?<!than )(?<!under )"
            r"(?<!to )(?<!and )(?<!- )(?<!at )(?<!for )(?<!first )(?<!between )(?<!from )"
            r"(?<!least )(?<!most )(?<!latest )(?<!earliest )(?<!until )(?<!till )(?<!upto )"
            r"(?<!of )(?<!only )(?<!another )(?<!wait )(?<!pause )(?<!another )(?<!than )"
            rf"(?P<t>{_NUM}) (?P<u>{_TU}) from now", at)
        self.consume(  # "by the 7 second mark"
            rf"(?:by|before|no later than) the (?P<t>{_NUM} (?:{_TU})) mark",
            timed("deadline", "by"))
        self.consume(
            rf"(?:no sooner than|not sooner than|not before|no earlier than|not earlier than"
            rf"|not until|only after|after|at the earliest at|at the earliest after|at least)"
            rf" (?P<t>{_NUM} (?:{_TU})){_TRAIL}", timed("not_before", "after"))
        self.consume(
            rf"(?:(?:taking|take|using|in) (?:no more than|at most|less than|under|not more than)"
            rf"|within the first|during the first|in the first|within|in under|in less than"
            rf"|in at most|in no more than|in fewer than|before the first"
            rf"|no later than|not later than|at the latest by|at the latest at|by|before"
            rf"|at most|under|in) (?P<t>{_NUM} (?:{_TU})){_TRAIL}", timed("deadline", "by"))
        # release the protected spans so the clause parser sees their words
        for a, b in waits:
            self.protect(a, b, used=False)


class Alias:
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


def tok_at(starts: list[int], pos: int) -> int:
    """The index of the word whose text covers string position ``pos``."""
    return max(bisect.bisect_right(starts, pos) - 1, 0)


__all__ = ["Extractor", "tok_at"]
