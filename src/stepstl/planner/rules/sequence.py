"""Pass 3b: the sequence of clauses: separators, "or" alternatives, "if ... otherwise ..." /
"unless" conditionals."""

from __future__ import annotations

from typing import Any

from stepstl.planner.lexicon import Phrase
from stepstl.planner.rules.clauses import ClauseParser
from stepstl.planner.rules.tokens import SENTENCE_END
from stepstl.planner.rules.tree import Choice, Clause, Cond, Condition, Once, Relation
from stepstl.planner.rules.words import BOUNDARY, KNOWN_VERBS, SEP_PHRASES


class Parser(ClauseParser):
    """Pass 3: a recursive-descent reader of the words left after pass 2."""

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
    def _once(self) -> Any:
        """ "once the red cube is in the tray, X": the condition's place (when the plan leaves
        it false) and then X, up to the end of the sentence."""
        cond_start = self.i
        cond = self.condition()
        if cond is None or not (self.end() or self.peek() in BOUNDARY):
            self.i = cond_start
            self._fail(cond_start, "a condition such as 'the red cube is in the tray'")
            return Once(Condition("", Phrase(""), "empty"), None, [])
        achieve = None
        rel_kind = {"on": "on", "left": "left", "right": "right", "front": "front",
                    "behind": "behind", "near": "next"}.get(cond.kind)
        if rel_kind is not None and not cond.negated and cond.ref is not None:
            achieve = Clause("place", cond.text, cond_start, self.i, objects=(cond.subject,),
                             relation=Relation(rel_kind, (cond.ref,), cond.distance, cond.text))
            self.clauses.append(achieve)
        self.take(",")
        self.take("then")
        return Once(cond, achieve, self.sequence(in_if=True))

    def _after(self, last: Clause | None, steps: list[Any], separated: bool) -> bool:
        """ "after putting X in Y, Z" (in order) / "Z after you put X in Y" (X first)."""
        save = self.i
        self.i += 1
        self.take("you have", "you", "we", "i", "having")
        clause = self.clause(last)
        if clause is None:
            self.i = save
            return False
        if steps and not separated:
            steps.insert(len(steps) - 1, clause)
        else:
            steps.append(clause)
        self.take(",")
        return True

    def _before(self, last: Clause | None) -> list[Any] | None:
        """ "before putting X in Y, do Z": Z, then the clause after "before"."""
        save = self.i
        self.i += 1
        self.take("you", "we", "i")
        first = self.clause(last)
        if first is None or not self.take(","):
            self.i = save
            return None
        self.take("then")
        body = self.sequence(in_if=True)
        if not body:
            self.i = save
            return None
        return body + [first]

    def sequence(self, *, in_if: bool = False) -> list[Any]:
        """Steps (clauses, choices, conditionals) up to the end, or, inside an "if", up to the
        end of the sentence or its "otherwise"."""
        steps: list[Any] = []
        last: Clause | None = None
        separated = True
        while not self.end():
            w = self.peek()
            if w in SENTENCE_END:
                if in_if:
                    return steps
                self.i += 1
                separated = True
                continue
            if in_if and w in ("otherwise", "else"):
                return steps
            if in_if and self.at("or else"):
                return steps
            if self.take(*SEP_PHRASES):
                separated = True
                continue
            if w == "once" or self.at("as soon as"):
                self.take("once", "as soon as")
                steps.append(self._once())
                separated = False
                continue
            if w == "after" and not (self.peek(1) or "")[:1].isdigit():
                got = self._after(last, steps, separated)
                if got:
                    separated = False
                    continue
            if w == "before" and not (self.peek(1) or "")[:1].isdigit():
                got = self._before(last)
                if got is not None:
                    steps += got
                    separated = False
                    continue
            if w in ("if", "unless", "only") and (w != "only" or self.peek(1) == "if"):
                self.take("only")
                self.i += 1
                negate = w == "unless"
                cond_start = self.i
                cond = self.condition()
                if cond is None or not (self.end() or self.peek() in BOUNDARY + ("otherwise",)
                                        or self.peek() in KNOWN_VERBS):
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
                self.take(",", ";", ".")  # "...; otherwise ...", "... . Otherwise, ..."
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
            before = self.i
            step = self.clause(last)
            if step is None and self.i == before:  # never loop on words no reader takes
                self._fail(before)
            if step is not None:
                steps.append(step)
                last = step if isinstance(step, Clause) else (
                    step.alternatives[-1][-1] if isinstance(step, Choice) else last)
                separated = False
        return steps


__all__ = ["Parser"]
