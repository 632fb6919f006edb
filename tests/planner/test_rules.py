"""The offline formalizer (``stepstl.planner.rules``): the instruction corpus, errors people can
act on, determinism, and random instructions from a small grammar."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st
from pydantic import TypeAdapter

from stepstl.compiler import compile_plan
from stepstl.errors import EntityReferenceError, FormalizationError, PlannerError
from stepstl.planner import PlanRequest, make_planner
from stepstl.planner.rules import RuleBasedPlanner
from stepstl.skills import DEFAULT_CATALOG
from stepstl.skills.catalog import CONSTRAINT_KINDS
from stepstl.skills.units import quantity, vector
from stepstl.spec import validate
from stepstl.spec.schema import Constraint
from stepstl.world import Scene, tabletop_scene

HERE = Path(__file__).parent
CORPUS = yaml.safe_load((HERE / "instructions.yaml").read_text(encoding="utf-8"))
SCENES = {"tabletop": tabletop_scene(), "sorting": Scene.load(HERE / "scenes" / "sorting.yaml")}
PLANNER = RuleBasedPlanner()
_CONSTRAINT = TypeAdapter(Constraint)


def plan(instruction: str, scene: str = "tabletop"):
    return PLANNER.plan(PlanRequest(instruction, SCENES[scene]))


# --- normal forms: every quantity in SI floats (rounded to the micrometre / microsecond) -------


def si(x: float) -> float:
    return round(float(x), 6) + 0.0


def norm_params(skill: str, params: dict) -> dict:
    out = {}
    for p in DEFAULT_CATALOG.get(skill).params:
        value = params.get(p.name, p.default)
        if value is None:
            continue
        if p.type == "entity":
            out[p.name] = value
        elif p.type in ("offset", "point"):
            out[p.name] = [si(x) for x in vector(value)]
        else:
            out[p.name] = si(quantity(value, p.type))
    return out


def norm_constraint(c: dict, *, with_text: bool) -> dict:
    model = _CONSTRAINT.validate_python(c)
    out = {"kind": model.kind, "applies_to": list(model.applies_to)}
    for name, typ, _req, _doc in CONSTRAINT_KINDS[model.kind].fields:
        value = getattr(model, name)
        out[name] = ([si(x) for x in vector(value)] if typ == "point"
                     else si(quantity(value, typ)))
    if with_text:
        out["text"] = model.text
    return out


def norm_constraints(items: list, expected: list) -> list:
    texts = [("text" in e) for e in expected] if expected else [False] * len(items)
    pairs = [norm_constraint(c, with_text=t) for c, t in zip(items, texts + [False] * len(items))]
    return sorted(pairs, key=lambda d: d["kind"])


def expected_subtask(e: dict) -> dict:
    params = {k: v for k, v in e.items() if k not in ("skill", "constraints")}
    return {"skill": e["skill"], "params": norm_params(e["skill"], params)}


# --- the corpus -------------------------------------------------------------------------------


def test_the_corpus_is_large_and_varied():
    assert len(CORPUS) >= 45
    assert len({c["id"] for c in CORPUS}) == len(CORPUS)
    assert len({c["instruction"] for c in CORPUS}) == len(CORPUS)
    assert sum(1 for c in CORPUS if c.get("scene", "tabletop") != "tabletop") >= 5


@pytest.mark.parametrize("case", CORPUS, ids=[c["id"] for c in CORPUS])
def test_corpus_instruction_gives_the_expected_spec(case):
    scene = SCENES[case.get("scene", "tabletop")]
    spec = plan(case["instruction"], case.get("scene", "tabletop"))
    assert spec.instruction == case["instruction"]
    assert validate(spec, DEFAULT_CATALOG, scene) == []
    compile_plan(spec, DEFAULT_CATALOG, scene)
    got = [{"skill": s.skill, "params": norm_params(s.skill, s.params)} for s in spec.subtasks]
    want = [expected_subtask(e) for e in case["subtasks"]]
    assert got == want
    for k, (sub, e) in enumerate(zip(spec.subtasks, case["subtasks"])):
        exp = e.get("constraints", [])
        actual = [c.model_dump(mode="json") for c in sub.constraints]
        ordered = sorted(exp, key=lambda d: d["kind"])
        assert norm_constraints(sorted(actual, key=lambda d: d["kind"]), ordered) == \
            [norm_constraint(c, with_text="text" in c) for c in ordered], f"subtask {k}"
        assert sub.description.strip(), f"subtask {k} has no description"
        assert all(c.text for c in sub.constraints), "every constraint quotes its words"
    exp = sorted(case.get("constraints", []), key=lambda d: d["kind"])
    actual = sorted((c.model_dump(mode="json") for c in spec.constraints), key=lambda d: d["kind"])
    assert norm_constraints(actual, exp) == [norm_constraint(c, with_text="text" in c) for c in exp]
    assert all(c.text and c.text in case["instruction"] for c in spec.constraints)
    text = " | ".join(s.description for s in spec.subtasks)
    for note in case.get("notes", []):
        assert note in text


def test_every_local_constraint_text_is_words_of_the_instruction():
    for case in CORPUS:
        spec = plan(case["instruction"], case.get("scene", "tabletop"))
        for sub in spec.subtasks:
            for c in sub.constraints:
                assert c.text in case["instruction"], (case["id"], c.text)


def test_make_planner_rules_is_the_rule_based_planner():
    planner = make_planner("rules")
    assert isinstance(planner, RuleBasedPlanner) and planner.name == "rules"


# --- errors -----------------------------------------------------------------------------------


@pytest.mark.parametrize("instruction, unmapped", [
    ("Juggle the red cube.", ("Juggle",)),
    ("Put the red cube hastily in the tray.", ("hastily",)),
    ("Put the red cube on the plate and wiggle.", ("wiggle",)),
    ("Put the red cube in the tray, then dance, then go home.", ("dance",)),
    ("Put the red cube in the tray quickly.", ("quickly",)),
])
def test_unmapped_words_are_quoted(instruction, unmapped):
    with pytest.raises(FormalizationError, match="could not map '" + unmapped[0]) as info:
        plan(instruction)
    assert info.value.unmapped == unmapped
    assert info.value.instruction == instruction
    assert "verbs: put, place" in str(info.value)


@pytest.mark.parametrize("instruction, phrase, candidates, listed", [
    ("Put the purple cube in the tray.", "the purple cube", (), "red_cube (small red cube)"),
    ("Put the cube in the tray.", "the cube", ("red_cube", "green_cube", "blue_cube"),
     "add a colour (e.g. 'the red cube')"),
    ("Put the red cube in the bowl.", "the bowl", ("white_bowl", "blue_bowl"), "white_bowl"),
    ("Put the small cube in the tray.", "the small cube", ("red_cube", "green_cube", "blue_cube"),
     "ambiguous"),
    ("Put the red cube in the dish.", "the dish", ("white_bowl", "blue_bowl", "plate"),
     "ambiguous"),
    ("Put it in the tray.", "it", (), "refers to nothing"),
    ("Put the banana on the plate.", "the banana", (), "names nothing"),
    ("Pick up the plate.", "the plate", ("red_cube", "green_cube", "blue_cube", "pink_mug"),
     "does not move"),
])
def test_references_that_match_none_or_several(instruction, phrase, candidates, listed):
    with pytest.raises(EntityReferenceError) as info:
        plan(instruction)
    assert info.value.phrase == phrase
    assert info.value.candidates == candidates
    assert listed in str(info.value)
    assert f"'{phrase}'" in str(info.value)


def test_same_coloured_candidates_are_told_apart_by_size():
    with pytest.raises(EntityReferenceError, match="add a size .'the bigger mug' or 'the smaller "
                       "mug'.") as info:
        plan("Put the white mug on the blue plate.", "sorting")
    assert info.value.candidates == ("small_mug", "big_mug")


def test_a_negated_action_needs_a_time():
    with pytest.raises(FormalizationError, match="cannot map the 'not'") as info:
        plan("Never put the red cube in the tray.")
    assert info.value.unmapped == ("Never",)


def test_sorting_names_the_cubes_without_a_same_coloured_container():
    with pytest.raises(EntityReferenceError, match=r"red_cube \(red\), green_cube \(green\)") \
            as info:
        plan("Put every block in the bowl of its colour.")
    assert info.value.candidates == ("red_cube", "green_cube")
    with pytest.raises(EntityReferenceError, match="blue_cube") as info:
        plan("Put every block in the bowl of its colour.", "sorting")
    assert info.value.candidates == ("blue_cube", "yellow_cube")


def test_conditions_that_leave_nothing_to_do():
    with pytest.raises(PlannerError, match="nothing to do.*'the tray is empty' is true"):
        plan("Put the red cube in the tray unless the tray is empty.")
    with pytest.raises(PlannerError, match="nothing to do.*is false"):
        plan("Put the green cube in the blue bowl if the mug is within 15 cm of the stove.")


def test_no_consistent_alternative_is_an_error():
    with pytest.raises(PlannerError, match="no alternative .* consistent.*window_too_early"):
        plan("Put the red cube in the blue bowl or in the tray within 1 second.")


def test_count_mismatch_in_a_comparison():
    with pytest.raises(EntityReferenceError, match="speaks of 3 bowls, but the scene has 2"):
        plan("Put the red cube in the bigger of the three bowls.", "sorting")


def test_repeated_timing_on_one_subtask_is_an_error():
    with pytest.raises(FormalizationError, match="both set the deadline"):
        plan("Put the red cube in the tray within 10 s before 8 s.")


# --- determinism and scope ---------------------------------------------------------------------


@pytest.mark.parametrize("case", CORPUS[::5], ids=[c["id"] for c in CORPUS[::5]])
def test_the_same_input_gives_identical_json(case):
    a = plan(case["instruction"], case.get("scene", "tabletop")).to_json()
    b = RuleBasedPlanner().plan(
        PlanRequest(case["instruction"], SCENES[case.get("scene", "tabletop")])).to_json()
    assert a == b
    json.loads(a)


def test_fillers_change_nothing_but_the_instruction():
    a = plan("Put the red cube in the tray.")
    b = plan("Please carefully put the red cube in the tray.")
    assert a.model_dump()["subtasks"] == b.model_dump()["subtasks"]


def test_offsets_are_si_numbers_not_strings():
    spec = plan("Put the red cube 80 mm left of the mug.")
    offset = spec.subtasks[1].params["offset"]
    assert all(isinstance(x, float) for x in offset)
    assert offset == pytest.approx([-0.08, 0.0, 0.0])


# --- random instructions from a small grammar -------------------------------------------------

OBJECTS = {"the red cube": "red_cube", "the green block": "green_cube", "the blue cube": "blue_cube",
           "the pink cup": "pink_mug"}
REFERENCES = {"the plate": "plate", "the tray": "tray", "the white bowl": "white_bowl",
              "the pink mug": "pink_mug", "the large plate": "plate"}
RELATIONS = {"left of": (-1, 0), "to the left of": (-1, 0), "right of": (1, 0),
             "to the right of": (1, 0), "in front of": (0, -1), "behind": (0, 1)}
NUMBER_WORDS = {1: "one", 2: "two", 3: "three", 4: "four", 5: "five", 6: "six", 7: "seven",
                8: "eight", 9: "nine", 10: "ten", 12: "twelve", 15: "fifteen", 20: "twenty"}
UNITS = {"cm": 0.01, "centimetres": 0.01, "centimeters": 0.01, "mm": 0.001, "millimetres": 0.001,
         "m": 1.0, "inches": 0.0254, "in": 0.0254}
TIMINGS = {"": None, " within 20 seconds": ("deadline", 20.0),
           " no sooner than 2 s": ("not_before", 2.0), " after 1 second": ("not_before", 1.0),
           " between 4 and 30 s": ("time_window", 4.0)}


@st.composite
def instructions(draw):
    obj = draw(st.sampled_from(sorted(OBJECTS)))
    ref = draw(st.sampled_from(sorted(r for r in REFERENCES if REFERENCES[r] != OBJECTS[obj])))
    rel = draw(st.sampled_from(sorted(RELATIONS)))
    unit = draw(st.sampled_from(sorted(UNITS)))
    metres = draw(st.integers(1, 12)) * 0.01
    value = metres / UNITS[unit]
    words = draw(st.booleans()) and unit not in ("m", "mm", "millimetres") and any(
        abs(value - k) < 1e-9 for k in NUMBER_WORDS)
    if words:
        number = NUMBER_WORDS[round(value)]
    else:
        number = f"{round(value, 4):g}"
    glue = "" if unit in ("cm", "mm") and draw(st.booleans()) and not words else " "
    timing = draw(st.sampled_from(sorted(TIMINGS)))
    verb = draw(st.sampled_from(["Put", "Place", "Move", "Bring", "Set"]))
    text = f"{verb} {obj} {number}{glue}{unit} {rel} {ref}{timing}."
    return text, OBJECTS[obj], REFERENCES[ref], RELATIONS[rel], round(value, 4) * UNITS[unit], \
        TIMINGS[timing]


@given(instructions())
def test_random_instructions_validate_with_the_right_offset(case):
    text, obj, ref, (sx, sy), metres, timing = case
    scene = SCENES["tabletop"]
    p = scene.platform
    r = scene.get(ref).position
    x, y = r[0] + sx * metres, r[1] + sy * metres
    if not (p.workspace_lo[0] <= x <= p.workspace_hi[0] and p.workspace_lo[1] <= y <= p.workspace_hi[1]):
        with pytest.raises(PlannerError, match="outside the workspace"):
            plan(text)
        return
    try:
        spec = plan(text)
    except PlannerError as exc:
        if "beyond its reach" not in str(exc):
            raise
        # the box is not reachability: a refusal for reach only at or past the arm's reach
        assert math.hypot(x - p.base[0], y - p.base[1]) > p.reach_at(p.table_height) - 0.03
        return
    assert validate(spec, DEFAULT_CATALOG, scene) == []
    assert [s.skill for s in spec.subtasks] == ["pick", "place"]
    place = spec.subtasks[1]
    assert place.params["object"] == obj and place.params["reference"] == ref
    assert place.params["offset"] == pytest.approx([sx * metres, sy * metres, 0.0], abs=1e-9)
    kinds = [c.kind for c in place.constraints]
    assert kinds == ([] if timing is None else [timing[0]])
    if timing is not None:
        c = place.constraints[0]
        assert getattr(c, {"deadline": "by", "not_before": "after", "time_window": "start"}[
            timing[0]]) == pytest.approx(timing[1])


_SOUP_TEXT = ("put place pick up the red green blue cube mug plate bowl white tray stove in on onto left "
        "right of behind in front next to between and then or if unless otherwise is empty not "
        "within 5 8 cm mm s seconds avoid avoiding stay away from by at least slowly stack build "
        "a tower at bottom top wait for go home hover above it them other one , . sort every "
        "colour its that have while throughout keeping clearance push 10 cm/s at most before "
        "after no sooner than later bigger smaller of two three inches move gripper")
SOUP = sorted(set(_SOUP_TEXT.split()))


@given(st.lists(st.sampled_from(SOUP), min_size=1, max_size=14))
def test_any_word_soup_gives_a_valid_spec_or_a_planner_error(words):
    scene = SCENES["tabletop"]
    try:
        spec = plan(" ".join(words))
    except PlannerError as exc:
        assert str(exc)
        return
    assert validate(spec, DEFAULT_CATALOG, scene) == []
