"""The clause parser's closed word lists: verbs, separators, gripper and home phrases."""

from __future__ import annotations

PICK_VERBS = ("pick", "grab", "grasp", "lift", "take", "collect", "fetch")
PLACE_VERBS = ("put", "place", "set", "drop", "lay", "position", "move", "bring", "carry",
               "get", "leave", "stand", "lower", "shift", "deposit", "rest", "plant", "park",
                "transfer", "take", "relocate", "deposit", "pop", "stick", "plonk")
PUSH_VERBS = ("push", "slide", "shove", "nudge", "drag")
GRIPPER = ("the gripper", "the end effector", "the end - effector", "the hand", "your hand",
            "the arm", "the robot arm", "your arm", "the tool", "yourself")
HOME = ("home position", "home pose", "home", "start position", "starting position",
         "start pose", "start")
ORDERS = ("from bottom to top", "bottom to top", "from the bottom up", "from top to bottom",
           "top to bottom")
SORT_WORDS = frozenset({
    "the", "all", "every", "each", "by", "colour", "color", "colours", "colors", "into", "in",
    "onto", "on", "to", "their", "its", "of", "same", "matching", "corresponding", "with", "that",
    "has", "have", "one", "ones", "where", "there", "is", "a", "an", "possible", "exists", "own",
    "respective", "according", "-", "coloured", "colored",
})
PARTIAL = (("that", "have", "one"), ("that", "has", "one"), ("where", "there", "is", "one"),
            ("if", "there", "is", "one"), ("where", "possible"), ("if", "possible"),
            ("where", "one", "exists"), ("that", "have", "a", "match"),
            ("that", "has", "a", "match"))


KNOWN_VERBS = frozenset(PICK_VERBS + PLACE_VERBS + PUSH_VERBS + (
    "stack", "hover", "wait", "pause", "go", "return", "head", "come", "reach", "sort", "arrange",
    "organize", "organise", "group", "build", "make", "form", "construct", "stay", "hold",
    "remain", "sit", "drive", "get", "release", "let", "keep"))
GERUNDS = {"putting": "put", "placing": "place", "moving": "move", "bringing": "bring",
            "carrying": "carry", "picking": "pick", "grabbing": "grab", "lifting": "lift",
            "pushing": "push", "sliding": "slide", "stacking": "stack", "hovering": "hover",
            "going": "go", "returning": "return", "setting": "set", "dropping": "drop",
            "taking": "take", "waiting": "wait"}
VERBS_AFTER_AND = KNOWN_VERBS
BOUNDARY = (",", ".", ";", "!", "?", ":", "then", "and", "or", "if", "unless", "otherwise",
             "else", "finally", "afterwards", "lastly")
SEP_PHRASES = (", and then", ", then", "and then", ", but", "but", "while you", "while",
                "as you", "when you", "after that", "after this", "afterwards",
                "and finally", "finally", "lastly", "next", "then", ", and", "and", ",", ":",
                "once done", "when done", "once that is done", "first", "firstly", "secondly",
                "thirdly", "subsequently")
STRUCTURE = frozenset({
    "left", "right", "front", "back", "bottom", "top", "middle", "gripper", "end", "hand",
    "arm", "home", "start", "starting", "same", "other", "first", "whole", "entire", "robot",
    "tool", "base", "side", "order", "edge", "centre", "center"})


#: Words that are never read as a verb at the start of a clause (lemmas would mislead).
NOT_VERBS = frozenset({"left", "right", "then", "and", "or", "the", "a", "an", "it", "them",
                       "once", "before", "after", "if", "unless", "while", "when", "one"})
#: "I'd like the cube moved ...": the clause's subject comes first.
WANT = ("i would like", "i would love", "i want", "i need", "we want", "we need",
        "we would like", "i wish", "i am asking for", "let us have", "let us get")
#: Words between a subject and where it goes ("should be placed", "needs to go", "ends up").
LINKS = frozenset({
    "should", "must", "needs", "need", "has", "have", "to", "be", "is", "are", "will", "would",
    "can", "gets", "get", "got", "being", "go", "goes", "end", "ends", "ended", "finish",
    "finishes", "belong", "belongs", "up", "sit", "sits", "rest", "rests", "land", "lands",
    "wind", "winds", "stay", "stays", "remain", "remains", "ought", "shall", "now", "then",
    "finally", "eventually", "somehow", "both", "all", "each", "together", "also",
})
SO_THAT = ("so that it ends up", "so it ends up", "so that it is", "so it is",
           "so that they end up", "so they end up", "so that it sits", "so it sits",
           "so that it lands", "so it lands", "so that they are", "so they are",
           "so that it goes", "so it goes", "such that it is", "until it is")
WHICHEVER = tuple(f"{c}whichever {v} {a}" for c in (", ", "") for v in ("is", "one is")
                  for a in ("closer", "nearer", "closest", "nearest"))
#: "largest first" and its kin -> the order of a "one by one" group.
ORDER_WORDS = {
    "largest": ("size", "large"), "biggest": ("size", "large"), "tallest": ("size", "large"),
    "smallest": ("size", "small"), "shortest": ("size", "small"), "big": ("size", "large"),
    "small": ("size", "small"), "leftmost": ("axis", 0, 1.0), "rightmost": ("axis", 0, -1.0),
    "nearest": ("axis", 1, 1.0), "closest": ("axis", 1, 1.0), "farthest": ("axis", 1, -1.0),
    "furthest": ("axis", 1, -1.0),
}

__all__ = ["BOUNDARY", "GERUNDS", "GRIPPER", "HOME", "KNOWN_VERBS", "LINKS", "NOT_VERBS", "ORDERS", "ORDER_WORDS", "PARTIAL", "PICK_VERBS", "PLACE_VERBS", "PUSH_VERBS", "SEP_PHRASES", "SORT_WORDS", "SO_THAT", "STRUCTURE", "VERBS_AFTER_AND", "WANT", "WHICHEVER"]
