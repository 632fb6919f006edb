"""The formalizer corpus (tests/planner/corpus/*.yaml): its scenes, its expected-spec notation,
and the comparison of a planned spec with the expectation (shared by the tests and
bench/formalizer_corpus.py).

Each corpus entry is ``[id, scene, instruction, expected]``; ``scene`` is ``tabletop`` (the
built-in scene) or a file under tests/planner/scenes/. ``expected`` is written by hand from the
words and the scene's poses (not from the planner's output), in this notation:

* ``"!reason"``: the instruction must be refused; reasons: ``entity`` (no such entity: an
  EntityReferenceError), ``window`` (an empty or reversed time window), ``keepout`` (a goal
  inside a keep-out zone), ``limit`` (a time beyond the platform's episode length),
  ``unmapped:WORD`` (a FormalizationError naming WORD), ``workspace`` (a target outside the
  workspace).
* otherwise subtasks separated by ``;``, then optionally ``||`` and the spec's global
  constraints. A subtask is ``SKILL ARGS {constraint} {constraint} ...``:

  - ``pick OBJ`` | ``place OBJ REF [DX,DY]`` | ``push OBJ REF [DX,DY]`` | ``stack OBJ BASE`` |
    ``hover TARGET [H]`` | ``move_to TARGET [DX,DY]`` | ``move_to @X,Y,Z`` (a point, cm) |
    ``wait SECONDS`` | ``home``
  - ``P OBJ REF [DX,DY]`` is ``pick OBJ; place OBJ REF [DX,DY]``, ``S OBJ BASE`` is
    ``pick OBJ; stack OBJ BASE``: their timing, hold, band and region constraints go on the
    place / stack, the others on both subtasks.
  - offsets ``DX,DY`` and heights ``H`` in cm; seconds for times.

  Constraints: ``window A B`` | ``deadline B`` | ``after A`` | ``hold D`` | ``avoid E1,E2 [M]``
  | ``safe C [E1,E2]`` | ``speed V`` (cm/s) | ``maxh H`` | ``minlift H`` | ``band E MIN MAX``
  (cm, ``-`` for none) | ``region XLO XHI YLO YHI`` (m, ``-`` for none); lengths in cm unless
  said.

A planned spec matches when its skills and entity parameters are equal, its offsets and
heights are within 5 mm, its times and speeds equal (to 1e-6), and its constraints are the same
kinds with the same fields and ``applies_to`` sets, on the same subtasks (constraint text and
subtask descriptions are not compared).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from stepstl.world import Scene, tabletop_scene

HERE = Path(__file__).parent
CORPUS_DIR = HERE / "corpus"
LENGTH_TOL = 0.005
_TIME_TOL = 1e-6


def scenes() -> dict[str, Scene]:
    out = {"tabletop": tabletop_scene()}
    for path in sorted((HERE / "scenes").glob("*.yaml")):
        out[path.stem] = Scene.load(path)
    return out


@dataclass(frozen=True)
class Entry:
    id: str
    scene: str
    instruction: str
    expected: str
    split: str


def load(split: str) -> list[Entry]:
    """The entries of ``corpus/<split>.yaml`` (``tuned``, ``heldout``, ``heldout2`` .. ``heldout4``)."""
    rows = yaml.safe_load((CORPUS_DIR / f"{split}.yaml").read_text(encoding="utf-8"))
    return [Entry(str(r[0]), str(r[1]), str(r[2]), str(r[3]), split) for r in rows]


# --- the notation -------------------------------------------------------------------------


@dataclass
class Expected:
    subtasks: list[dict[str, Any]] = field(default_factory=list)
    constraints: list[dict[str, Any]] = field(default_factory=list)
    refusal: str | None = None


_GOAL_ONLY = ("time_window", "deadline", "not_before", "hold_for", "distance_band", "region")


def _cm(s: str) -> float:
    return float(s) / 100.0


def _opt(s: str, scale: float) -> float | None:
    return None if s == "-" else float(s) * scale


def _constraint(text: str) -> dict[str, Any]:
    parts = text.split()
    k, a = parts[0], parts[1:]
    if k == "window":
        return {"kind": "time_window", "start": float(a[0]), "end": float(a[1])}
    if k == "deadline":
        return {"kind": "deadline", "by": float(a[0])}
    if k == "after":
        return {"kind": "not_before", "after": float(a[0])}
    if k == "hold":
        return {"kind": "hold_for", "duration": float(a[0])}
    if k == "avoid":
        out: dict[str, Any] = {"kind": "avoid", "applies_to": a[0].split(",")}
        if len(a) > 1:
            out["margin"] = _cm(a[1])
        return out
    if k == "safe":
        out = {"kind": "safe_height", "clearance": _cm(a[0])}
        if len(a) > 1:
            out["applies_to"] = a[1].split(",")
        return out
    if k == "speed":
        return {"kind": "speed_limit", "max_speed": _cm(a[0])}
    if k == "maxh":
        return {"kind": "max_height", "height": _cm(a[0])}
    if k == "minlift":
        return {"kind": "min_lift", "height": _cm(a[0])}
    if k == "band":
        return {"kind": "distance_band", "applies_to": [a[0]], "min": _opt(a[1], 0.01),
                "max": _opt(a[2], 0.01)}
    if k == "region":  # an axis without bounds is null
        x = None if a[0] == a[1] == "-" else [_opt(a[0], 1.0), _opt(a[1], 1.0)]
        y = None if a[2] == a[3] == "-" else [_opt(a[2], 1.0), _opt(a[3], 1.0)]
        return {"kind": "region", "x": x, "y": y}
    raise ValueError(f"unknown constraint {k!r} in the corpus notation")


def _offset(s: str) -> list[float]:
    dx, dy = (float(v) / 100.0 for v in s.split(","))
    return [dx, dy, 0.0]


def parse_expected(text: str) -> Expected:
    text = text.strip()
    if text.startswith("!"):
        return Expected(refusal=text[1:])
    body, _, glob = text.partition("||")
    exp = Expected(constraints=[_constraint(c) for c in re.findall(r"\{([^}]*)\}", glob)])
    for sub in body.split(";"):
        sub = sub.strip()
        cons = [_constraint(c) for c in re.findall(r"\{([^}]*)\}", sub)]
        words = re.sub(r"\{[^}]*\}", " ", sub).split()
        skill, args = words[0], words[1:]
        if skill in ("P", "S"):
            pick = {"skill": "pick", "params": {"object": args[0]},
                    "constraints": [c for c in cons if c["kind"] not in _GOAL_ONLY]}
            if skill == "P":
                params: dict[str, Any] = {"object": args[0], "reference": args[1]}
                if len(args) > 2:
                    params["offset"] = _offset(args[2])
                goal = {"skill": "place", "params": params, "constraints": cons}
            else:
                goal = {"skill": "stack", "params": {"object": args[0], "base": args[1]},
                        "constraints": cons}
            exp.subtasks += [pick, goal]
            continue
        params = {}
        if skill == "pick":
            params = {"object": args[0]}
        elif skill in ("place", "push"):
            params = {"object": args[0], "reference": args[1]}
            if len(args) > 2:
                params["offset"] = _offset(args[2])
        elif skill == "stack":
            params = {"object": args[0], "base": args[1]}
        elif skill == "hover":
            params = {"target": args[0]}
            if len(args) > 1:
                params["height"] = _cm(args[1])
        elif skill == "move_to" and args[0].startswith("@"):
            params = {"point": [float(v) / 100.0 for v in args[0][1:].split(",")]}
        elif skill == "move_to":
            params = {"target": args[0]}
            if len(args) > 1:
                params["offset"] = _offset(args[1])
        elif skill == "wait":
            params = {"duration": float(args[0])}
        elif skill == "home":
            skill = "go_home"
        else:
            raise ValueError(f"unknown skill {skill!r} in the corpus notation")
        exp.subtasks.append({"skill": skill, "params": params, "constraints": cons})
    return exp


# --- comparison ---------------------------------------------------------------------------

_LENGTH_FIELDS = {"offset", "point", "height", "margin", "clearance", "min", "max", "x", "y"}


def _close(a: Any, b: Any, tol: float) -> bool:
    if isinstance(a, list) or isinstance(b, list):
        return (isinstance(a, list) and isinstance(b, list) and len(a) == len(b)
                and all(_close(x, y, tol) for x, y in zip(a, b)))
    if a is None or b is None:
        return a is None and b is None
    if isinstance(a, str) or isinstance(b, str):
        return a == b
    return abs(float(a) - float(b)) <= tol


def _norm_value(v: Any) -> Any:
    if isinstance(v, list) and len(v) == 3 and all(isinstance(x, (int, float)) for x in v):
        return [float(x) for x in v]
    return v


def _same_fields(got: dict[str, Any], want: dict[str, Any], defaults: dict[str, Any]) -> bool:
    keys = (set(got) | set(want)) - {"text", "anchor", "description", "applies_to", "kind"}
    for k in keys:
        g = _norm_value(got.get(k, defaults.get(k)))
        w = _norm_value(want.get(k, defaults.get(k)))
        if k == "offset":
            g = g if g is not None else [0.0, 0.0, 0.0]
            w = w if w is not None else [0.0, 0.0, 0.0]
        if k in ("x", "y"):  # a region axis open on both sides reads null or [null, null]
            g = None if g == [None, None] else g
            w = None if w == [None, None] else w
        tol = LENGTH_TOL if k in _LENGTH_FIELDS else _TIME_TOL
        if not _close(g, w, tol):
            return False
    return True


def _constraint_key(c: dict[str, Any]) -> str:
    return c["kind"]


#: Catalog defaults of optional constraint fields (a missing field means the default).
_DEFAULTS = {"avoid": {"margin": 0.0}, "safe_height": {"clearance": 0.05},
             "goal_position": {"tolerance": 0.01}}


def _same_constraints(got: list[dict[str, Any]], want: list[dict[str, Any]]) -> bool:
    if sorted(map(_constraint_key, got)) != sorted(map(_constraint_key, want)):
        return False
    rest = list(got)
    for w in want:
        hit = next((g for g in rest if g["kind"] == w["kind"]
                    and set(g.get("applies_to") or []) == set(w.get("applies_to") or [])
                    and _same_fields({k: v for k, v in g.items() if v is not None},
                                     {k: v for k, v in w.items() if v is not None},
                                     _DEFAULTS.get(w["kind"], {}))), None)
        if hit is None:
            return False
        rest.remove(hit)
    return True


def differences(spec: dict[str, Any], exp: Expected) -> list[str]:
    """What differs between a planned spec (JSON dict) and the expectation (empty: a match)."""
    out: list[str] = []
    got = spec.get("subtasks", [])
    if [s["skill"] for s in got] != [s["skill"] for s in exp.subtasks]:
        return [f"skills {[s['skill'] for s in got]} != {[s['skill'] for s in exp.subtasks]}"]
    for k, (g, w) in enumerate(zip(got, exp.subtasks)):
        gp = {a: b for a, b in g.get("params", {}).items() if b is not None}
        if not _same_fields(gp, w["params"], {}) or any(
                gp.get(a) != b for a, b in w["params"].items() if isinstance(b, str)):
            out.append(f"subtask {k} params {gp} != {w['params']}")
        if not _same_constraints([dict(c) for c in g.get("constraints", [])], w["constraints"]):
            out.append(f"subtask {k} constraints {g.get('constraints')} != {w['constraints']}")
    if not _same_constraints([dict(c) for c in spec.get("constraints", [])], exp.constraints):
        out.append(f"global constraints {spec.get('constraints')} != {exp.constraints}")
    return out


def refusal_reason(exc: Exception) -> str:
    """The corpus reason an exception stands for (see the module docstring), or ``other``."""
    from stepstl.errors import EntityReferenceError, FormalizationError

    msg = str(exc).lower()
    if isinstance(exc, EntityReferenceError):
        return "entity"
    if "keep-out" in msg:
        return "keepout"
    if "episode" in msg:
        return "limit"
    if "outside the workspace" in msg:
        return "workspace"
    if "window" in msg and ("empty" in msg or "ends" in msg or "no time" in msg):
        return "window"
    if isinstance(exc, FormalizationError):
        return "unmapped:" + ",".join(getattr(exc, "unmapped", ()) or ())
    return "other"


def refused_rightly(exc: Exception, want: str) -> bool:
    got = refusal_reason(exc)
    if want.startswith("unmapped:"):
        # the words are compared case-blind: the refusal quotes them as typed ("Quickly put")
        return got.startswith("unmapped:") and want.split(":", 1)[1].lower() in got.lower()
    return got == want
