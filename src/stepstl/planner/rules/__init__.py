"""The offline formalizer: a deterministic, rule-based System 2 for a controlled fragment of English.

``RuleBasedPlanner().plan(request)`` turns an instruction such as "Within 5 to 8 seconds, put the
red cube 8 cm left of the pink mug, avoiding the stove" into a :class:`~stepstl.spec.TaskSpec`.
It works in four passes, each accounting for every word (one module each, all small):

1. **Tokens** (:mod:`.tokens`). Lower-cased words with their character spans; contractions
   and possessives split ("don't" -> "do not", "mug's" -> "mug 's"); number words before a unit
   read as numbers ("three inches" -> 3 inches), a bare count after "for" as seconds; dotted
   abbreviations ("2 in."); speed units merged ("10 cm / s" -> ``cm/s``); filler phrases
   (politeness, hedges before numbers, asides: :data:`.tokens.FILLER_PHRASES`) dropped; the
   scene's multi-word categories joined ("paper towel" -> ``paper_towel``).
2. **Constraint phrases** (:mod:`.phrases`). Regular patterns over the word string find
   avoidance, clearance, speed, height ("never lift it higher than 15 cm" -> ``max_height``,
   "lift it at least 8 cm" -> ``min_lift``), target regions ("no closer than 10 cm to X" ->
   ``distance_band``, "with x between A and B m" -> ``region``) and timing ("within 5 to 8 s",
   "3 to 6 s from now", "during the first 3 s", "no sooner than", "for N s"). Each phrase
   becomes a marker; its words the constraint's ``text``. Wait phrases are protected. Each
   pattern is searched once over the string (linear in its length).
3. **Clauses** (:mod:`.reader`, :mod:`.clauses`, :mod:`.sequence`). A recursive-descent
   parser reads noun phrases (counts, exceptions, superlatives: :mod:`stepstl.planner.lexicon`),
   relations (offsets on one or two axes, sides, egocentric directions, moves from where the
   object is), clauses (verbs lemmatized with lemminflect; subject-first and passive forms;
   keep-above-then-release; stack, tower, sort, hover, move_to, wait, home) and their sequence
   (then / after that / finally, "before doing X, Y", "after X, Y", "once C, X", "or" and
   "whichever is closer", "if ... otherwise / else ...", "unless").
4. **Grounding** (:mod:`.placing`, :mod:`.grounding`, :mod:`.planner`). Noun phrases resolve to
   entities; relations become skills with SI offsets (left = -x, right = +x, in front of = -y,
   behind = +y); conditions are evaluated on the poses the earlier subtasks leave; "or"
   alternatives are tried in stated (or nearest-first) order and the first whose compiled plan
   passes :func:`~stepstl.compiler.check_consistency` is kept. Times beyond the platform's
   episode length, empty windows, zero waits and goals inside a keep-out zone are refused with
   their reason; the spec is validated against the catalog (:func:`draft` returns it before
   that step).

Scope: timing, distance-band and region phrases attach to the goal subtask of their clause (the
place, not the pick), task-anchored. Avoid / clearance / speed phrases are global in a one-clause instruction, when
introduced by "while" or marked "throughout" / "at all times", or when they stand as their own
comma-separated segment at the start or end of the instruction; otherwise they attach to every
subtask of their clause (a phrase standing between two clauses belongs to the one before it,
unless it follows "then" / "and" / a comma and directly opens the next clause: "..., then within
8 s put the blue cube ...", "... and slowly put ...").
"""

from stepstl.planner.rules.planner import UNDERSTOOD, RuleBasedPlanner, draft, formalize
from stepstl.planner.rules.tokens import tokenize

__all__ = ["UNDERSTOOD", "RuleBasedPlanner", "draft", "formalize", "tokenize"]
