"""The clause parser's reading primitives: the word stream, noun phrases, distances, durations
and spatial relations."""

from __future__ import annotations

import bisect
import functools
from typing import Any

from stepstl.errors import EntityReferenceError
from stepstl.planner import quantities as q
from stepstl.planner.lexicon import COLORS, FILLERS, SIZE_WORDS, Phrase, Vocabulary, read_phrase
from stepstl.planner.rules.tokens import Tok
from stepstl.planner.rules.tree import Clause, Item, Relation
from stepstl.planner.rules.words import STRUCTURE, VERBS_AFTER_AND

_EGO_LEFT = ("to the robot 's left of", "to the robot 's left", "on the robot 's left of",
             "to your left of", "on your left of", "to your left", "to my left of",
             "on the robot 's left side of")
_EGO_RIGHT = ("to the robot 's right of", "to the robot 's right", "on the robot 's right of",
              "to your right of", "on your right of", "to your right", "to my right of",
              "on the robot 's right side of")
_CLOSER = ("closer to you than", "nearer to you than", "closer to the robot than",
           "nearer to the robot than", "closer to me than", "nearer to me than", "closer than",
           "nearer than", "toward you from", "towards you from", "toward the robot from",
           "towards the robot from")
_FARTHER = ("further away than", "farther away than", "further from you than",
            "farther from you than", "further from the robot than", "farther from the robot than",
            "further back than", "farther back than", "further than", "farther than",
            "away from you from", "further away from you than", "farther away from you than")


@functools.lru_cache(maxsize=4096)
def _split(phrase: str) -> tuple[str, ...]:
    return tuple(phrase.split())


#: Words that end a relation ("... 5 cm to the right, then ...").
_ENDS = frozenset({",", ".", ";", "!", "?", ":", "then", "and", "or", "if", "unless",
                   "otherwise", "else", "finally", "afterwards", "lastly", "before", "after",
                   "once", "one"})


class Reader:
    """The words left after pass 2 and the readers of the clause parser's pieces."""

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
            self.markers.append((bisect.bisect_left(keep, a), item))
        self.i = 0
        self.clauses: list[Clause] = []
        self.unmapped: list[tuple[str, str]] = []  # (words, why)
        self.wanted = False  # the clause began with "I would like" / "I want" (subject first)

    # --- words --------------------------------------------------------------------------
    def peek(self, k: int = 0) -> str | None:
        j = self.i + k
        return self.w[j] if j < len(self.w) else None

    def at(self, phrase: str) -> bool:
        seq = _split(phrase)
        w, i = self.w, self.i
        return i < len(w) and w[i] == seq[0] and tuple(w[i:i + len(seq)]) == seq

    def take(self, *phrases: str) -> str | None:
        if self.i >= len(self.w):
            return None
        here = self.w[self.i]
        for p in phrases:
            seq = _split(p)
            if seq[0] == here and tuple(self.w[self.i:self.i + len(seq)]) == seq:
                self.i += len(seq)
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
        if j < len(self.w) and self.w[j].isalpha() and self.w[j] not in STRUCTURE:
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
            if nxt is None or self.peek() in VERBS_AFTER_AND:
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

    def direction(self) -> str | None:
        """left / right / front / behind from the words at the cursor (with their "of"), else
        None. Egocentric forms: "to your left of", "to the robot's right of", "closer to you
        than" (front: toward the robot, -y), "further away than" / "forward of" (behind, +y)."""
        if self.take(*_EGO_LEFT):
            return "left"
        if self.take(*_EGO_RIGHT):
            return "right"
        if self.take(*_CLOSER):
            return "front"
        if self.take(*_FARTHER):
            return "behind"
        if self.take("to the left", "on the left", "to the left - hand side", "left", "leftward",
                     "on the left side of", "to the left side of", "at the left side of"):
            self.take("of", "from", "side of", "- hand side of")
            return "left"
        if self.take("to the right", "on the right", "right", "rightward", "on the right side of",
                     "to the right side of", "at the right side of"):
            self.take("of", "from", "side of", "- hand side of")
            return "right"
        if self.take("in front of", "to the front of", "on the near side of", "at the near side of",
                     "on the front side of", "at the front of", "before"):
            return "front"
        if self.take("behind", "in back of", "at the back of", "to the back of",
                     "on the far side of", "at the far side of", "on the back side of",
                     "forward of", "ahead of", "beyond"):
            return "behind"
        return None

    def _shift_direction(self) -> str | None:
        """Directions of a move from where the object is ("5 cm closer to you", "3 cm back")."""
        if not (self.end() or self.peek() in _ENDS):
            save = self.i
            got = self.take("closer to you", "nearer to you", "toward you", "towards you",
                            "closer to the robot", "towards the robot", "toward the robot",
                            "further away", "farther away", "away from you", "further back",
                            "farther back", "forward", "forwards", "backward", "backwards",
                            "back", "to the left", "to the right", "leftward", "rightward",
                            "left", "right", "upwards", "upward", "up", "higher", "downwards",
                            "downward", "down", "lower")
            if got is not None and (self.end() or self.peek() in _ENDS):
                if "left" in got:
                    return "left"
                if "right" in got:
                    return "right"
                if got in ("upwards", "upward", "up", "higher"):
                    return "up"
                if got in ("downwards", "downward", "down", "lower"):
                    return "down"
                if got in ("further away", "farther away", "away from you", "further back",
                           "farther back", "forward", "forwards"):
                    return "behind"
                return "front"
            self.i = save
        return None

    def _side_of(self, start: int) -> Relation | None:
        """ "on the mug's far side" / "at the tray's left edge": a side of a possessed entity."""
        save = self.i
        if not self.take("on", "at", "to", "by"):
            return None
        got = read_phrase(self.w, self.i, self.vocab)
        if got is None or got[1] >= len(self.w) or self.w[got[1]] != "'s":
            self.i = save
            return None
        ph = Phrase(**{**got[0].__dict__, "text": self.text(self.i, got[1])})
        self.i = got[1] + 1
        side = self.peek()
        if side in ("edge", "side", "rim", "border") and not (
                self.peek(1) is not None and self.peek(1) not in _ENDS):
            self.i += 1  # "at the plate's edge": beside it, as "next to"
            return Relation("next", (ph,), None, self.text(start, self.i))
        kind = {"far": "behind", "back": "behind", "rear": "behind", "near": "front",
                "front": "front", "left": "left", "right": "right"}.get(side or "")
        if kind is None or self.peek(1) not in ("side", "edge", "end"):
            self.i = save
            return None
        self.i += 2
        return Relation(kind, (ph,), None, self.text(start, self.i))

    def relation(self, *, gripper: bool = False) -> Relation | None:
        start = self.i
        if self.at("at") and q.is_number(self.peek(1) or ""):
            self.i += 1  # "at 10 cm to the left of the mug"
        d = self.distance()
        if d is None:
            self.i = start
        kind = None
        self.take("just", "directly")
        if d is None:
            side = self._side_of(start)
            if side is not None:
                return side
        if self.peek() == "right" and self.peek(1) in ("next", "beside", "behind", "in", "above",
                                                        "on", "over", "between"):
            self.i += 1
        kind = self.direction()
        if kind is not None:
            if d is not None and self.at("and") and q.is_number(self.peek(1) or ""):
                save = self.i
                self.i += 1
                d2 = self.distance()
                kind2 = self.direction() if d2 is not None else None
                if kind2 is not None and (kind2 in ("left", "right")) != (kind in ("left",
                                                                                     "right")):
                    ref = self.phrase()
                    if ref is not None:
                        off = {"left": (-1, 0), "right": (1, 0), "front": (0, -1),
                               "behind": (0, 1)}
                        dx = off[kind][0] * d + off[kind2][0] * d2
                        dy = off[kind][1] * d + off[kind2][1] * d2
                        return Relation("offset", (ref,), None, self.text(start, self.i),
                                        offset=(dx, dy))
                self.i = save
        elif self.take("above", "over", "on top of", "onto", "on to", "on", "upon", "atop"):
            kind = "above" if self.w[self.i - 1] in ("above", "over") else "on"
        elif self.take("into", "inside of", "inside", "in"):
            kind = "in"
        elif self.take("next to", "beside", "alongside", "near", "close to", "by the side of",
                       "at the edge of", "by the edge of", "on the edge of", "at the side of",
                       "next to the edge of", "by"):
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
        if kind is None and d is not None:
            kind = self._shift_direction()
            if kind in ("up", "down"):  # "move the gripper 10 cm up"
                return Relation("shift", (), d, self.text(start, self.i), offset=(0.0, 0.0),
                                lift=d if kind == "up" else -d)
            if kind is not None:  # "move the cube 5 cm to the right": from where it is
                off = {"left": (-d, 0.0), "right": (d, 0.0), "front": (0.0, -d),
                       "behind": (0.0, d)}[kind]
                return Relation("shift", (), d, self.text(start, self.i), offset=off)
        if kind is None or (d is not None and kind not in ("left", "right", "front", "behind",
                                                            "above")):
            self.i = start
            return None
        if d is not None and kind in ("left", "right", "front", "behind") and (
                self.end() or self.peek() in _ENDS):
            off = {"left": (-d, 0.0), "right": (d, 0.0), "front": (0.0, -d),
                   "behind": (0.0, d)}[kind]
            return Relation("shift", (), d, self.text(start, self.i), offset=off)
        ref = self.phrase()
        if ref is None:
            self.i = start
            return None
        if kind == "next" and self.at("'s") and self.peek(1) in ("edge", "side", "rim"):
            self.i += 2  # "next to the plate's edge"
        if d is None and self.at(",") and q.is_number(self.peek(1) or "") \
                and self.peek(2) in q.LENGTH_UNITS and self.peek(3) == "away":
            self.i += 1  # "to your left of the mug, 5 cm away"
            d = self.distance()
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
                if ph is None or self.peek() in VERBS_AFTER_AND:
                    self.i = save
                    break
                nxt = Relation(out[-1].kind, (ph,), out[-1].distance, self.text(a, self.i))
            out.append(nxt)
        return out


__all__ = ["Reader"]
