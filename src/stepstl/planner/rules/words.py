"""The clause parser's closed word lists: verbs, separators, gripper and home phrases."""

from __future__ import annotations

PICK_VERBS = ("pick", "grab", "grasp", "lift", "take", "collect", "fetch")
PLACE_VERBS = ("put", "place", "set", "drop", "lay", "position", "move", "bring", "carry",
                "transfer", "take", "relocate", "deposit")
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
    "remain", "sit", "drive", "get"))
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


__all__ = ["BOUNDARY", "GERUNDS", "GRIPPER", "HOME", "KNOWN_VERBS", "ORDERS", "PARTIAL", "PICK_VERBS", "PLACE_VERBS", "PUSH_VERBS", "SEP_PHRASES", "SORT_WORDS", "STRUCTURE", "VERBS_AFTER_AND"]
