"""Pass 3a: one clause at a time: its verb, objects and relation (place, pick, push, stack,
tower, sort, hover, move_to, wait, home)."""

from __future__ import annotations

from typing import Any

from stepstl.planner import quantities as q
from stepstl.planner.lexicon import Phrase, read_phrase, verb_lemma
from stepstl.planner.rules.reader import Reader
from stepstl.planner.rules.tokens import SENTENCE_END
from stepstl.planner.rules.tree import Choice, Clause, Item, Relation
from stepstl.planner.rules.words import (
    BOUNDARY,
    GERUNDS,
    GRIPPER,
    HOME,
    KNOWN_VERBS,
    LINKS,
    NOT_VERBS,
    ORDER_WORDS,
    ORDERS,
    PARTIAL,
    PICK_VERBS,
    PLACE_VERBS,
    PUSH_VERBS,
    SO_THAT,
    SORT_WORDS,
    WANT,
    WHICHEVER,
)


class ClauseParser(Reader):
    """Reads clauses (see :class:`~stepstl.planner.rules.sequence.Parser` for the sequence)."""

    # --- clauses ------------------------------------------------------------------------
    def clause(self, previous: Clause | None) -> Any:
        self.take("can you", "could you", "would you", "i want you to", "go ahead and",
                  "make sure to", "try to", "you should", "first", "firstly", "then", "either")
        self.wanted = bool(self.take(*WANT))
        start = self.i
        negated = bool(self.take("do not", "never"))
        c = self._clause(self.i, previous)
        if c is None:
            return None
        if isinstance(c, Choice) and self.take(*WHICHEVER):
            c.nearest = True
        if negated:
            for alt in ([c] if isinstance(c, Clause) else [a[0] for a in c.alternatives]):
                alt.negated = True
                alt.start = start
        step = c
        if isinstance(c, Clause):
            c.end = self.i
            c.text = self.text(start, self.i)
            if c.kind != "mention":  # a fronted subject owns no constraint phrases
                self.clauses.append(c)
        return step

    def _clause(self, start: int, previous: Clause | None) -> Any:
        w = self.peek()
        if w in GERUNDS:  # "while putting the red cube ..."
            w = self.w[self.i] = GERUNDS[w]
        elif w is not None and w not in KNOWN_VERBS and w not in NOT_VERBS and w.isalpha():
            lemma = verb_lemma(w)  # "placing", "relocates", "lowered" -> the base form
            if lemma in KNOWN_VERBS:
                w = self.w[self.i] = lemma
        if w in ("release", "let") or (w in ("drop",) and self.peek(1) in ("it", "them")
                                       and self.peek(2) in BOUNDARY + (None,)):
            got = self._release(start)
            if got is not None:
                return got
            if w == "let":  # "let us tidy up ...": not a release, and no other verb
                return self._fail(start)
        if w in ("keep", "hold") and (self.peek(1) not in ("it", "them", "still", "there") or (
                self.peek(1) in ("it", "them") and self.peek(2) in ("above", "over"))):
            got = self._carry_over(start)
            if got is not None:
                return got
        if w in ("build", "make", "form", "construct") and self.peek(1) in ("a", "the") \
                and self.peek(2) in ("tower", "stack", "pile"):
            self.i += 3
            return self._tower(start, None)
        if w in ("hand", "give", "pass", "offer", "present"):
            got = self._handover(start)
            if got is not None:
                return got
        if w in ("swap", "switch", "exchange", "interchange", "trade"):
            got = self._swap(start)
            if got is not None:
                return got
        if w in ("arrange", "line", "lay", "put", "place", "set", "organize", "organise",
                 "position", "move", "order"):
            got = self._row(start)
            if got is not None:
                return got
        if w == "stack":
            self.i += 1
            return self._stack(start)
        if w in ("sort", "arrange", "organize", "organise", "group") or (
            w in PLACE_VERBS and self.peek(1) in ("every", "each", "all") and self._by_colour()
        ):
            self.i += 1
            return self._sort(start)
        if w == "wait" or w == "pause" or (w in ("stay", "hold", "remain", "sit")
                                           and self.peek(1) == "still"):
            self.i += 2 if self.peek(1) == "still" else 1
            self.take("another", "a further", "an additional", "an extra", "a further")
            self.take("for")
            until = self.take("until", "till") is not None
            self.take("another", "a further", "an additional", "an extra")
            self.take("at least", "about", "around", "roughly", "exactly")
            d = self.duration()
            if d is None:
                return self._fail(start)
            if until and previous is not None:  # the clock's time when it starts is unknown
                return self._fail(start, "'wait until N s' is read only as the plan's first "
                                  "step; say 'wait N s' or give the next step 'after N s'")
            return Clause("wait", "", start, value=d)  # "wait until 4 s" first: wait 4 s
        home = self._home(start)
        if home is not None:
            return home
        if w == "home" and (self.peek(1) is None or self.peek(1) in BOUNDARY):
            self.i += 1  # "Home.": a terse order to go home
            return Clause("home", "", start)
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
            any(self.at(f"{w} {g}") for g in GRIPPER)
            or self.peek(1) in ("to", "toward", "towards", "above", "over")
            or (self.peek(1) is not None and q.is_number(self.peek(1)))
            or (self.peek(1) in ("up", "down", "upwards", "downwards")
                and q.is_number(self.peek(2) or "") and w in ("go", "move"))
        ):
            self.i += 1
            self.take(*GRIPPER)
            return self._gripper(start)
        if w in ("lower", "raise", "lift", "drop") and any(self.at(f"{w} {g}") for g in GRIPPER):
            # "lower the gripper (by) 10 cm": a vertical move from where the tool is
            self.i += 1
            self.take(*GRIPPER)
            self.take("by")
            d = self.distance()
            if d is None:
                return self._fail(start)
            sign = 1.0 if w == "raise" or w == "lift" else -1.0
            return Clause("move_to", "", start, relation=Relation(
                "shift", (), d, self.text(start, self.i), offset=(0.0, 0.0), lift=sign * d))
        if w in PUSH_VERBS:
            self.i += 1
            objs = self.phrases(bare_colors=True)
            rels = self.relations() if objs else []
            if not rels:
                return self._fail(start)
            return self._alternatives(start, "push", objs, rels)
        if w in PICK_VERBS or w in PLACE_VERBS:
            self.i += 1
            picky = w in PICK_VERBS
            self.take("up", "down", "hold of")
            objs = self.phrases(bare_colors=True)
            if not objs:
                return self._fail(start)
            self.take("up", "down", "over")
            lift = self._lift(start) if w in ("lift", "raise") else None
            self.take(*SO_THAT)
            rels = self.relations() or self._resync()
            if rels:
                got = self._alternatives(start, "place", objs, rels, self._order())
                for alt in [got] if isinstance(got, Clause) else [a[0] for a in got.alternatives]:
                    alt.items += [lift] if lift is not None else []
                return got
            if picky:
                return Clause("pick", "", start, objects=tuple(objs),
                              items=[lift] if lift is not None else [])
            return self._fail(start, f"'{self.text(start, self.i)}' does not say where to",
                              at=self.i)
        subject = self._subject_first(start)
        if subject is not None:
            return subject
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

    def _lift(self, start: int) -> Item | None:
        """ "lift the red cube at least 10 cm (high)": a min_lift on the clause."""
        a = self.i
        if not self.take("at least", "by at least", "a minimum of", "no less than"):
            return None
        d = self.distance()
        if d is None:
            self.i = a
            return None
        self.take("high", "up", "off the table", "above the table", "into the air")
        return Item("min_lift", {"height": d}, (), self.text(a, self.i))

    def _order(self) -> tuple[Any, ...] | None:
        """ "one by one, largest first" / "one at a time, starting with the blue one"."""
        save = self.i
        self.take(",")
        if not self.take("one by one", "one at a time", "one after another",
                         "one after the other", "individually", "in turn"):
            self.take("the")
            got = self.take(*ORDER_WORDS)
            if got is not None and self.take("first", "one first", "ones first"):
                return ORDER_WORDS[got]  # "..., largest first"
            self.i = save
            return None
        order: tuple[Any, ...] = ("stated",)
        save = self.i
        self.take(",")
        self.take("the")
        got = self.take(*ORDER_WORDS)
        if got is not None and self.take("first", "one first", "ones first"):
            return ORDER_WORDS[got]
        self.i = save
        self.take(",")
        if self.take("starting with", "beginning with", "first", "starting from"):
            ph = self.phrase(bare_colors=True)
            if ph is not None:
                return ("first", ph)
        self.i = save
        self.take(",")
        ph = self.phrase(bare_colors=True)  # "..., the blue one first"
        if ph is not None and self.take("first", "goes first", "comes first"):
            return ("first", ph)
        self.i = save
        return order

    def _subject_first(self, start: int) -> Any:
        """ "The green cube should finish in the tray", "the mug goes next to the bowl", "I'd
        like the cube moved to the tray": a subject, linking words, then where it goes."""
        save = self.i
        links = 0
        if self.peek() in ("can", "could", "will", "would", "should", "shall") and read_phrase(
                self.w, self.i + 1, self.vocab, bare_colors=True) is not None:
            self.i += 1  # "can the red cube be put on the plate?"
            links += 1
        got = read_phrase(self.w, self.i, self.vocab, bare_colors=True)
        if got is None:
            self.i = save
            return None
        objs = self.phrases(bare_colors=True)
        while not self.end() and (self.peek() in LINKS or self._verb_form(self.peek())):
            if self.peek() == "to" and not (self.peek(1) in LINKS
                                            or self._verb_form(self.peek(1) or "")):
                break  # "moved to the tray": "to" starts the relation
            self.i += 1
            links += 1
        if objs and not links and self.at(",") and self._verb_form(self.peek(1) or "") \
                or objs and not links and self.at(",") and self.peek(1) in KNOWN_VERBS:
            self.i += 1  # "The red cube, put it in the tray": the subject stands first
            return Clause("mention", "", start, objects=tuple(objs))
        if objs and not links and not self.wanted and (
                self.at("into") or self.at("onto") or (self.at(",") and self.peek(1) in (
                    "into", "onto"))):
            self.take(",")  # "Orange block into the basket.": a terse, verbless order
            links = 1
        elif objs and not links and not self.wanted and start == self._line_start(start) and (
                self.peek() in ("to", "on", "in")) and self._terse_target():
            links = 1  # "Sponge to dish.", "Mug on board.", "red block -> dish"
        if not objs or not (links or self.wanted):
            self.i = save
            return None
        rels = self.relations()
        if not rels:
            self.i = save
            return None
        return self._alternatives(start, "place", objs, rels, self._order())

    def _line_start(self, start: int) -> int:
        """Where the sentence holding ``start`` begins (after a sentence end or a colon)."""
        j = start
        while j > 0 and self.w[j - 1] not in (".", ";", "!", "?", ":"):
            j -= 1
        return j

    def _terse_target(self) -> bool:
        """A verbless order's place: one entity phrase right after "to" / "on" / "in",
        then the end of the clause (a comma, a sentence end, "then", "and")."""
        got = read_phrase(self.w, self.i + 1, self.vocab, bare_colors=True)
        if got is None:
            return False
        j = got[1]
        return j >= len(self.w) or self.w[j] in BOUNDARY

    @staticmethod
    def _verb_form(word: str) -> bool:
        return word.isalpha() and word not in NOT_VERBS and verb_lemma(word) in PLACE_VERBS

    def _release(self, start: int) -> Any:
        """ "release it" / "let go of it" / "drop it": put the held object down where the
        gripper hovers."""
        self.i += 1
        self.take("go of", "go", "of")
        objs = self.phrases() if self.peek() not in BOUNDARY else []
        self.take("go", "down")
        if not (self.end() or self.peek() in BOUNDARY):
            self.i = start
            return None
        return Clause("release", "", start, objects=tuple(objs))

    def _carry_over(self, start: int) -> Any:
        """ "keep the red cube above the bowl (for 2 s)": pick it and hover over the bowl."""
        self.i += 1
        objs = self.phrases()
        if len(objs) != 1 or not self.take("above", "over"):
            self.i = start
            return None
        target = self.phrase()
        if target is None:
            self.i = start
            return None
        return Clause("carry_over", "", start, objects=tuple(objs), chain=(target,))

    def _resync(self) -> list[Relation]:
        """Skip unknown words before a relation ("put the cube hastily in the bowl")."""
        here = self.i
        stop = here
        while stop < len(self.w) and self.w[stop] not in BOUNDARY:
            stop += 1
        for k in range(here + 1, stop):
            self.i = k
            rels = self.relations()
            if rels and (self.end() or self.peek() in BOUNDARY):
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
        if self.take(*HOME):
            return Clause("home", "", start)
        if w == "return" and (self.end() or self.peek() in BOUNDARY):
            self.i = save + 1
            return Clause("home", "", start)
        self.i = save
        return None

    def _handover(self, start: int) -> Clause | None:
        """ "hand me the cup", "hand over the block", "give the cube to me"."""
        save = self.i
        self.i += 1
        to_me = self.take("me over", "over to me", "me", "us", "over") is not None
        objs = self.phrases(bare_colors=True)
        if objs and self.take("over to me", "over to us", "to me", "to us",
                              "to the user", "to the person", "to the human") is not None:
            to_me = True
        elif objs and self.at("over") and (self.peek(1) is None or self.peek(1) in BOUNDARY):
            self.i += 1  # "hand the cube over" (not "pass the cube over the stove")
            to_me = True
        if not objs or not to_me:
            self.i = save
            return None
        return Clause("handover", "", start, objects=tuple(objs))

    def _swap(self, start: int) -> Clause | None:
        """ "swap the red and blue cubes", "switch the positions of A and B", "swap A with B"."""
        save = self.i
        self.i += 1
        self.take("the positions of", "the places of", "positions of", "places of", "round",
                  "around")
        objs = self.phrases(bare_colors=True)
        if len(objs) == 1 and self.take("with", "and"):
            objs += self.phrases(bare_colors=True)
        if not objs:
            self.i = save
            return None
        self.take("round", "around", "over", "places", "positions", "their places",
                  "their positions")
        return Clause("swap", "", start, objects=tuple(objs))

    def _row(self, start: int) -> Clause | None:
        """ "arrange the cubes in a row", "line up the blocks", "put the cups side by side"."""
        save = self.i
        self.i += 1
        up = self.take("up", "out") is not None
        objs = self.phrases(bare_colors=True)
        if self.w[start] == "line" and not up:
            up = self.take("up") is not None  # "line the cubes up"
        got = self.take("in a row", "in a line", "in a straight line", "into a row",
                        "into a line", "side by side", "in one row", "in a single row",
                        "next to each other", "beside each other")
        if not objs or (got is None and not (self.w[start] == "line" and up)):
            self.i = save
            return None
        self.take("from left to right", "left to right")
        return Clause("row", "", start, objects=tuple(objs))

    def _gripper(self, start: int) -> Any:
        save = self.i
        self.take("to", "by")
        up = self.take("upwards", "upward", "up", "downwards", "downward", "down")
        if up is not None:  # "move the gripper up by 5 cm"
            self.take("by")
            d = self.distance()
            if d is not None:
                return Clause("move_to", "", start, relation=Relation(
                    "shift", (), d, self.text(save, self.i), offset=(0.0, 0.0),
                    lift=d if up.startswith("up") else -d))
            self.i = save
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
                      rels: list[Relation], order: tuple[Any, ...] | None = None) -> Any:
        alts = [Clause(kind, "", start, objects=tuple(objs), relation=r, order=order)
                for r in rels]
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
            if any(self.at(o) for o in ORDERS) or self.at(":"):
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
        order = self.take(*ORDERS)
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
        while j < len(self.w) and self.w[j] not in SENTENCE_END and self.w[j] not in (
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
            elif w not in SORT_WORDS:
                break
            words.append(w)
            self.i += 1
        if len(heads) > 2:
            return self._fail(start, "sorting takes one kind of object and one kind of "
                              "container", at=start)
        if not any(w in ("colour", "color", "colours", "colors") for w in words) or not heads:
            return self._fail(start, "sorting is by colour ('sort the cubes by colour into the "
                              "bowls', 'put every block in the bowl of its colour')")
        partial = any(tuple(words[k:k + len(p)]) == p for p in PARTIAL for k in range(len(words)))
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
        while j < len(self.w) and self.w[j] not in BOUNDARY:
            if j > start and first_entity is None and \
                    read_phrase(self.w, j, self.vocab) is not None:
                first_entity = j
            j += 1
        a, b = start, j
        if at is not None and at < j:
            a = at
        elif start < len(self.w) and self.w[start] not in KNOWN_VERBS and first_entity:
            b = first_entity
        if b <= a:
            a, b = start, max(j, start + 1)
        if b > len(self.w):  # nothing left: quote the dangling word before it ("... or")
            a, b = max(len(self.w) - 1, 0), len(self.w)
            why = why or "nothing follows it"
        self.unmapped.append((self.text(a, b), why))
        self.i = max(j, start + 1)


__all__ = ["ClauseParser"]
