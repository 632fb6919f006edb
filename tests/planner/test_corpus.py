"""The formalizer corpus (tests/planner/corpus/): every instruction of the tuned split gives its
hand-written expected spec, or is refused for the expected reason. The held-out split is only
scored by bench/formalizer_corpus.py (it is never used to tune the parser).

Entries whose expected spec uses constraint kinds this catalog does not define yet
(``max_height``, ``min_lift``, ``distance_band``, ``region``) are compared on the planner's
parse result (:func:`stepstl.planner.rules.draft`); their validation runs once the kinds exist.
"""

from __future__ import annotations

import pytest
import yaml

from stepstl.errors import PlannerError
from stepstl.planner import PlanRequest
from stepstl.planner.rules import RuleBasedPlanner, draft
from stepstl.skills import DEFAULT_CATALOG
from stepstl.skills.catalog import CONSTRAINT_KINDS
from stepstl.spec import validate

from .corpus_spec import HERE, differences, load, parse_expected, refused_rightly, scenes

SCENES = scenes()
TUNED = load("tuned")
HELDOUT = load("heldout")
HELDOUT2 = load("heldout2")
PLANNER = RuleBasedPlanner()


def _kinds(entry) -> set[str]:
    exp = parse_expected(entry.expected)
    kinds = {c["kind"] for c in exp.constraints}
    for s in exp.subtasks:
        kinds |= {c["kind"] for c in s["constraints"]}
    return kinds


def test_the_corpus_has_300_instructions_on_three_scenes_and_a_quarter_held_out():
    old = yaml.safe_load((HERE / "instructions.yaml").read_text(encoding="utf-8"))
    total = len(TUNED) + len(HELDOUT) + len(HELDOUT2) + len(old)
    assert total >= 300
    # two held-out splits, each written before the parser was tuned in its round; together
    # well over a quarter of the corpus
    assert len(HELDOUT) >= 80 and len(HELDOUT2) >= 80
    assert len(HELDOUT) + len(HELDOUT2) >= 0.25 * total
    ids = [e.id for e in TUNED + HELDOUT + HELDOUT2]
    assert len(set(ids)) == len(ids)
    tuned = [e.instruction for e in TUNED] + [c["instruction"] for c in old]
    assert len(set(tuned)) == len(tuned)
    assert len({e.instruction for e in HELDOUT}) == len(HELDOUT)
    # h058 repeats an instruction of instructions.yaml (found after the split was written);
    # the benchmark scores the held-out split without it
    assert [e.id for e in HELDOUT if e.instruction in tuned] == ["h058"]
    assert len({e.instruction for e in HELDOUT2}) == len(HELDOUT2)
    # x020 ("Go home.") repeats an instruction of instructions.yaml; not scored either
    seen = set(tuned) | {e.instruction for e in HELDOUT}
    assert [e.id for e in HELDOUT2 if e.instruction in seen] == ["x020"]
    assert {e.scene for e in HELDOUT2} >= {"tabletop", "sorting", "kitchen", "desk"}
    for split in (TUNED, HELDOUT, HELDOUT2):
        assert {e.scene for e in split} >= {"tabletop", "sorting", "kitchen"}
        assert sum(1 for e in split if e.expected.startswith("!")) >= 5


@pytest.mark.parametrize("entry", TUNED, ids=[e.id for e in TUNED])
def test_tuned_instruction_gives_the_expected_spec(entry):
    scene = SCENES[entry.scene]
    exp = parse_expected(entry.expected)
    request = PlanRequest(entry.instruction, scene)
    if exp.refusal is not None:
        with pytest.raises(PlannerError) as info:
            draft(request)
        assert refused_rightly(info.value, exp.refusal), str(info.value)
        return
    got = draft(request)
    assert differences(got, exp) == []
    assert got["instruction"] == entry.instruction
    missing = _kinds(entry) - set(CONSTRAINT_KINDS)
    if missing:
        pytest.skip(f"validation waits for the constraint kinds {sorted(missing)} (the semantics "
                    "branch adds them to the catalog)")
    spec = PLANNER.plan(request)
    assert validate(spec, DEFAULT_CATALOG, scene) == []
    assert differences(spec.model_dump(mode="json"), exp) == []
