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

from stepstl.planner.rules.planner import UNDERSTOOD, RuleBasedPlanner, draft, formalize
from stepstl.planner.rules.tokens import tokenize

__all__ = ["UNDERSTOOD", "RuleBasedPlanner", "draft", "formalize", "tokenize"]
