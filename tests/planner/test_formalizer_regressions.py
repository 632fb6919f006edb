"""Regression tests of the offline formalizer, named after what broke (issues 13 and 16), and
property tests over the corpus: politeness around an instruction changes nothing."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stepstl.errors import EntityReferenceError, FormalizationError, PlannerError
from stepstl.planner import PlanRequest
from stepstl.planner.rules import draft, formalize
from stepstl.world import tabletop_scene
from stepstl.world.scene import Pose

from .corpus_spec import differences, load, parse_expected, scenes

SCENES = scenes()
TABLETOP = tabletop_scene()


def plan(text: str, scene: str = "tabletop"):
    return draft(PlanRequest(text, SCENES[scene]))


def targets(spec) -> list[tuple[str, dict]]:
    return [(s["skill"], {k: v for k, v in s["params"].items() if v is not None})
            for s in spec["subtasks"]]


# --- issue 13 bugs ----------------------------------------------------------------------------


def test_a_scene_category_box_resolves_instead_of_meaning_cube():
    spec = plan("Put the red box on the cutting board.", "kitchen")
    assert targets(spec)[1] == ("place", {"object": "red_box", "reference": "cutting_board"})
    # where the scene has no boxes, "box" still means a cube
    assert targets(plan("Put the red box in the tray."))[0] == ("pick", {"object": "red_cube"})


def test_the_plural_boxs_reads_as_boxes():
    spec = plan("Put the boxs in the white bowl.", "kitchen")
    assert [p["object"] for s, p in targets(spec) if s == "pick"] == ["red_box", "blue_box"]


def test_while_avoiding_the_scene_name_with_an_article():
    spec = plan("Put the red cube in the tray while avoiding the pink_mug.")
    assert [c["applies_to"] for c in spec["constraints"]] == [["pink_mug"]]


def test_sorting_with_a_bowl_outside_the_workspace_names_the_workspace():
    moved = SCENES["sorting"].with_poses({"red_bowl": Pose((0.5, 0.42, 0.025))})
    with pytest.raises(PlannerError, match="outside the workspace") as info:
        formalize(PlanRequest("Sort the cubes by colour into the containers that have one.",
                              moved))
    assert "a bug" not in str(info.value)


def test_multi_word_categories_are_one_noun():
    spec = plan("Put the paper towel on the cutting board, avoiding the coffee maker.", "kitchen")
    assert targets(spec)[1] == ("place", {"object": "paper_towel", "reference": "cutting_board"})
    assert spec["constraints"][0]["applies_to"] == ["coffee_maker"]


@pytest.mark.parametrize("text, expected", [
    ("The red cube, put it in the tray.", "P red_cube tray"),
    ("The red cube and the mug, put them in the tray, avoiding the stove.",
     "P red_cube tray; P pink_mug tray || {avoid stove}"),
])
def test_a_fronted_subject_is_what_the_pronoun_means(text, expected):
    assert differences(plan(text), parse_expected(expected)) == []


# --- must refuse, for the right reason ----------------------------------------------------------


def test_a_time_beyond_the_episode_length_is_refused():
    with pytest.raises(PlannerError, match="episode length"):
        plan("Put the red cube in the tray within 100000000 seconds.")
    with pytest.raises(PlannerError, match="episode length"):
        plan("Wait for 100000 seconds.")


def test_wait_for_zero_seconds_is_a_user_message_not_a_bug():
    with pytest.raises(PlannerError, match="waits for no time") as info:
        plan("Wait for 0 seconds.")
    assert "bug" not in str(info.value)


@pytest.mark.parametrize("text", ["Put the red cube in the tray between 5 and 5 seconds.",
                                  "Put the red cube in the tray within 8 to 5 s."])
def test_an_empty_time_window_is_refused(text):
    with pytest.raises(PlannerError, match="window .* is empty") as info:
        plan(text)
    assert "bug" not in str(info.value)


def test_a_goal_inside_a_keep_out_zone_is_refused():
    with pytest.raises(PlannerError, match="keep-out zone of white_bowl"):
        plan("Put the green cube in the white bowl while staying 5 cm away from the white bowl.")


def test_no_such_entity_is_an_entity_error():
    with pytest.raises(EntityReferenceError, match="banana"):
        plan("Put the red cube in the banana.")


def test_content_words_are_named_with_the_nearest_phrasing_and_fillers_are_not():
    with pytest.raises(FormalizationError, match=r"'plaec' \(did you mean 'place'\?\)") as info:
        plan("Please plaec the red cube in the tray, thanks.")
    assert info.value.unmapped == ("plaec",)
    with pytest.raises(FormalizationError) as info:
        plan("Could you kindly put the red cube in the tray and frobnicate the mug?")
    assert info.value.unmapped == ("frobnicate",)


# --- issue 16: long inputs ----------------------------------------------------------------------


def test_a_long_sequence_of_clauses_plans_without_recursion():
    text = "Put the red cube in the tray" + ", then go home" * 1500 + "."
    spec = plan(text)
    assert len(spec["subtasks"]) == 1502


def test_thousands_of_repeated_constraint_phrases_become_one_constraint_each():
    text = "Put the red cube in the tray" + ", avoiding the stove" * 1000 + "."
    spec = plan(text)
    assert len(spec["constraints"]) == 1000


# --- properties over the tuned corpus -----------------------------------------------------------

_PLAIN = [e for e in load("tuned") if not e.expected.startswith("!")
          and e.instruction[:1].isupper() and e.instruction.endswith(".")
          and not e.instruction.lower().startswith(("please", "could", "can", "would", "kindly",
                                                     "i ", "make", "go ahead", "hey"))]
_PREFIXES = ["Please ", "Could you please ", "Kindly ", "Hey robot, please ", "Can you "]
_SUFFIXES = [".", ", please.", ", thanks.", ", thank you!"]


@settings(max_examples=40, deadline=None)
@given(entry=st.sampled_from(_PLAIN), prefix=st.sampled_from(_PREFIXES),
       suffix=st.sampled_from(_SUFFIXES))
def test_politeness_around_an_instruction_changes_nothing(entry, prefix, suffix):
    text = prefix + entry.instruction[0].lower() + entry.instruction[1:-1] + suffix
    spec = plan(text, entry.scene)
    assert differences(spec, parse_expected(entry.expected)) == []


@pytest.mark.parametrize("text", [
    "if the red cube is in the tray, wait 1 second, otherwise put the red cube in the tray "
    "within 100000000 seconds",
    "either put the red cube in the tray or put the green cube in the tray within 100000000 "
    "seconds",
])
def test_an_absurd_time_in_a_branch_planning_drops_is_refused(text):
    # bench/fuzz.py found these accepted: the value sat in the branch the plan leaves out
    with pytest.raises(PlannerError, match="beyond the platform's episode length"):
        formalize(PlanRequest(text, tabletop_scene()))


@pytest.mark.parametrize("tail, words", [
    ("keeping 10000000000000000000000000000000000000000 m above the other objects",
     "longer than the workspace diagonal"),
    ("at most 36000 cm/s", "faster than any tabletop arm"),
])
def test_an_absurd_size_in_a_branch_planning_drops_is_refused(tail, words):
    # bench/fuzz.py: the 'otherwise' branch of a condition that holds never reached validation
    text = ("Put the pink cup on the plate if the plate is empty, otherwise put it in the tray "
            + tail)
    with pytest.raises(PlannerError, match=words):
        formalize(PlanRequest(text, tabletop_scene()))
