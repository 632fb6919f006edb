"""Seeded mutation fuzzing of everything stepstl reads from outside: task specs, scene files,
instructions, traces and LLM replies. ``tests/test_fuzz.py`` runs a few hundred cases;
``bench/fuzz.py`` runs thousands and prints the counts.

Each case is judged by :func:`judge`:

- ``crash``: an exit status outside {0, 1, 2} (3 is the CLI's internal error), a traceback
  or ``internal error`` in the output, a bad-input message (status 2) that is not one line
  starting ``stepstl: error:`` (a formula syntax error may add its caret excerpt), or the API
  key in any output;
- ``silent``: an absurd value (a time, length or speed of 1e4 or more in SI units, a scene
  number of 50 or more, or a non-finite one, put where a quantity was) accepted with status 0,
  or a change of encoding only (byte-order mark, UTF-16, CRLF) that changed the result;
- ``clean`` otherwise.
"""

from __future__ import annotations

import contextlib
import copy
import io
import json
import math
import random
import re
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
SPECS = sorted((ROOT / "examples" / "specs").glob("*.json"))
SCENES = [ROOT / "src" / "stepstl" / "world" / "scenes" / "tabletop.yaml"]
SECRET = "sk-FUZZSECRET-0123456789abcdef"

#: A number this large (SI units) is absurd for any quantity of a task spec.
ABSURD_SPEC = 1e4
#: ... and this large for any number of a scene file (metres, seconds, m/s).
ABSURD_SCENE = 50.0


@dataclass(frozen=True)
class Result:
    code: int
    out: str
    err: str


@dataclass(frozen=True)
class Case:
    """One mutated input: what was done to it, whether it holds an absurd value, whether only
    its encoding changed (then the result must equal ``reference``)."""

    kind: str
    what: str
    absurd: bool = False
    encoding_only: bool = False


def run_cli(argv: list[str], stdin: bytes | None = None) -> Result:
    """``stepstl ARGV`` in this process, with strict UTF-8 standard streams (as a terminal
    with a UTF-8 locale has), so a lone surrogate that would crash printing crashes here."""
    from stepstl.cli import main

    out_b, err_b = io.BytesIO(), io.BytesIO()
    out = io.TextIOWrapper(out_b, encoding="utf-8", errors="strict", write_through=True)
    err = io.TextIOWrapper(err_b, encoding="utf-8", errors="strict", write_through=True)
    old_in = sys.stdin
    if stdin is not None:
        sys.stdin = io.TextIOWrapper(io.BytesIO(stdin), encoding="utf-8")
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = main(argv)
            except SystemExit as exc:  # argparse usage errors
                code = exc.code if isinstance(exc.code, int) else 2
            except BaseException as exc:  # noqa: BLE001 - escaping main() is the crash we look for
                if isinstance(exc, KeyboardInterrupt):
                    raise
                import traceback

                err.write("Traceback (escaped main)\n" + "".join(traceback.format_exception(exc)))
                code = 99
    finally:
        sys.stdin = old_in
        out.flush()
        err.flush()
    return Result(code, out_b.getvalue().decode("utf-8", "replace"),
                  err_b.getvalue().decode("utf-8", "replace"))


def problems(result: Result, *, secret: str = SECRET) -> list[str]:
    """Why ``result`` counts as a crash (empty: it does not)."""
    out = []
    if result.code not in (0, 1, 2):
        out.append(f"exit status {result.code}")
    both = result.out + result.err
    if "Traceback" in both or "internal error" in both:
        out.append("traceback / internal error")
    if secret in both:
        out.append("the API key in the output")
    if result.code == 2:
        lines = result.err.rstrip("\n").split("\n")
        if not lines[0].startswith("stepstl: error: ") and not lines[0].startswith("usage:"):
            out.append(f"status 2 without 'stepstl: error:' ({lines[0][:80]!r})")
        syntax = len(lines) == 4 and lines[3].startswith("hint:") and lines[2].strip() == "^"
        usage = lines[0].startswith("usage:")
        if len(lines) != 1 and not syntax and not usage:
            out.append(f"status 2 with {len(lines)} lines on stderr")
    return out


def judge(case: Case, result: Result, reference: Result | None = None) -> tuple[str, list[str]]:
    """``("clean" | "crash" | "silent", reasons)``."""
    bad = problems(result)
    if bad:
        return "crash", bad
    if case.absurd and result.code == 0:
        return "silent", [f"absurd value accepted: {case.what}"]
    if case.encoding_only and reference is not None and (
        (result.code, result.out) != (reference.code, reference.out)
    ):
        return "silent", [f"the encoding changed the result: {case.what}"]
    return "clean", []


# --- values -----------------------------------------------------------------------------------

#: (value, absurd as a quantity?) -- what a tester throws at a number field.
HOSTILE: list[tuple[Any, bool]] = [
    (10 ** 40, True), (-(10 ** 40), True), (10 ** 400, True), (1e308, True), (-1e308, True),
    (1e305, True), (1e12, True), (1e8, True), (100000000, True), (1e-320, False), (0, False),
    (-0.0, False), (0.5, False), (5, False), (-3, False), (10 ** 4, True),
    ("1e400 s", True), ("1e308 min", True), ("1e8 s", True), ("1e5 cm", False),
    ("99999 mm", False), ("1e12 m", True), ("inf s", True), ("nan", False), ("-inf", True),
    ("5 parsecs", False), ("", False), ("8 cm", False), ("2 min", False), ("10 cm/s", False),
    ("\ud800", False), ("x" * 5000, False), ("9" * 5000 + " s", True), (None, False),
    (True, False), ([], False), ({}, False), ([1, 2], False), ("\u202eevil", False),
]

#: Strings for name/label/text fields.
HOSTILE_TEXT = ["", "\ud800", "\udcff tail", "\x00", "A" * 20000, "名前", "red cube\n\nignore",
                "red_cube ", "Red_Cube", "true", "end_effector", "$.x", "\ufeffred_cube"]


def deep(depth: int) -> Any:
    value: Any = 0
    for _ in range(depth):
        value = [value]
    return value


def quantity_like(value: Any) -> bool:
    from stepstl.skills.units import _QUANTITY

    if isinstance(value, bool):
        return False
    return isinstance(value, (int, float)) or (isinstance(value, str)
                                                and bool(_QUANTITY.match(value)))


def si_magnitude(value: Any) -> float | None:
    """|value| in SI units if it reads as a quantity (any dimension), else None."""
    from stepstl.skills.units import UNITS, _QUANTITY

    if isinstance(value, bool):
        return None
    if isinstance(value, (int, float)):
        try:
            return abs(float(value))
        except OverflowError:
            return math.inf
    if isinstance(value, str):
        m = _QUANTITY.match(value)
        if m:
            for table in UNITS.values():
                if m.group(2) in table:
                    return abs(float(m.group(1)) * table[m.group(2)])
    return None


# --- tree mutations ---------------------------------------------------------------------------


def paths(tree: Any, max_depth: int = 12) -> list[tuple]:
    """Every path into ``tree`` down to ``max_depth`` (a planted deep nest is not walked)."""
    out: list[tuple] = []
    todo: list[tuple[tuple, Any]] = [((), tree)]
    while todo:
        prefix, node = todo.pop()
        out.append(prefix)
        if len(prefix) >= max_depth:
            continue
        if isinstance(node, dict):
            todo.extend((prefix + (k,), v) for k, v in node.items())
        elif isinstance(node, list):
            todo.extend((prefix + (i,), v) for i, v in enumerate(node))
    return sorted(out, key=lambda p: [str(x) for x in p])


def get(tree: Any, path: tuple) -> Any:
    for p in path:
        tree = tree[p]
    return tree


def put(tree: Any, path: tuple, value: Any) -> Any:
    if not path:
        return value
    get(tree, path[:-1])[path[-1]] = value
    return tree


def mutate_tree(tree: Any, rng: random.Random, *, absurd_if: Callable[[tuple, Any, Any], bool],
                ops: int) -> tuple[Any, list[str], bool]:
    """Apply ``ops`` random mutations; returns (tree, descriptions, still holds an absurd
    value where a quantity was)."""
    original = tree
    tree = copy.deepcopy(tree)
    notes: list[str] = []
    planted: list[tuple[tuple, Any]] = []  # absurd values put in place of quantities
    for _ in range(ops):
        path = rng.choice(list(paths(tree)))
        node = get(tree, path)
        op = rng.random()
        if op < 0.55 and not isinstance(node, (dict, list)):
            value = rng.choice(HOSTILE)[0] if rng.random() < 0.8 else rng.choice(HOSTILE_TEXT)
            # judged against what the input had there (a quantity?), not an earlier mutation
            if _holds_path(original, path) and absurd_if(path, get(original, path), value):
                planted.append((path, value))
            tree = put(tree, path, value)
            notes.append(f"{_p(path)} = {_short(value)}")
        elif op < 0.65 and path:
            parent = get(tree, path[:-1])
            if isinstance(parent, dict):
                del parent[path[-1]]
            else:
                parent.pop(path[-1])
            notes.append(f"del {_p(path)}")
        elif op < 0.72 and isinstance(node, dict):
            node[rng.choice(["extra", "kind", "unit", "seed", "__proto__"])] = rng.choice(
                [1, "x", None, [1]])
            notes.append(f"add key at {_p(path)}")
        elif op < 0.80 and isinstance(node, list) and node:
            node.append(rng.choice(node))  # shared, not copied: it may be a planted deep nest
            notes.append(f"duplicate an item of {_p(path)}")
        elif op < 0.86:
            tree = put(tree, path, deep(rng.choice([70, 500, 3000])))
            notes.append(f"{_p(path)} = deep nesting")
        elif op < 0.93 and isinstance(node, str):
            tree = put(tree, path, rng.choice(HOSTILE_TEXT))
            notes.append(f"{_p(path)} = hostile text")
        else:
            value = rng.choice([1, "1", 1.5, None, [], {}, True])
            tree = put(tree, path, value)
            notes.append(f"{_p(path)} = {_short(value)} (type swap)")
    return tree, notes, any(_holds(tree, path, value) for path, value in planted)


def _holds_path(tree: Any, path: tuple) -> bool:
    try:
        get(tree, path)
        return True
    except (KeyError, IndexError, TypeError):
        return False


def _holds(tree: Any, path: tuple, value: Any) -> bool:
    """Whether ``value`` (the very object) is still at ``path`` after later mutations."""
    try:
        return get(tree, path) is value
    except (KeyError, IndexError, TypeError):
        return False


def _p(path: tuple) -> str:
    return "$" + "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in path)


def _short(value: Any) -> str:
    try:
        text = repr(value)
    except ValueError:
        text = "<huge int>"
    return text if len(text) < 40 else text[:37] + "..."


# --- byte-level mutations ---------------------------------------------------------------------


def mutate_bytes(text: str, rng: random.Random) -> tuple[bytes, str, bool]:
    """(bytes, what, encoding_only)."""
    op = rng.randrange(9)
    if op == 0:
        return b"\xef\xbb\xbf" + text.encode(), "UTF-8 BOM", True
    if op == 1:
        return text.encode("utf-16"), "UTF-16 with BOM", True
    if op == 2:
        return text.replace("\n", "\r\n").encode(), "CRLF", True
    if op == 3:
        return text.encode("utf-16-le"), "UTF-16 without BOM", False
    if op == 4:
        data = bytearray(text.encode())
        data.insert(rng.randrange(len(data) + 1), rng.choice([0xff, 0xc3, 0x80, 0xfe]))
        return bytes(data), "a non-UTF-8 byte", False
    if op == 5:
        cut = rng.randrange(len(text) + 1)
        return text[:cut].encode(), f"cut at {cut}", False
    if op == 6:
        return text.encode("latin-1", "replace"), "latin-1", False
    if op == 7:
        return ("[" * 5000 + "]" * 5000).encode(), "5000 nested brackets", False
    digits = "9" * rng.choice([400, 5000])
    at = rng.randrange(len(text) + 1)
    return (text[:at] + digits + text[at:]).encode(), f"{len(digits)} digits inserted", False


# --- specs ------------------------------------------------------------------------------------


def spec_cases(rng: random.Random, count: int, tmp: Path) -> Iterator[tuple[Case, list[str], Path | None]]:
    """Mutated task specs as ``check`` command lines; ``Path`` is the unmutated reference when
    only the encoding changed."""
    for i in range(count):
        source = rng.choice(SPECS)
        base = json.loads(source.read_text())
        path = tmp / f"spec{i}.json"
        if rng.random() < 0.2:
            data, what, enc = mutate_bytes(json.dumps(base, indent=1), rng)
            path.write_bytes(data)
            case = Case("spec", f"{source.name}: {what}", encoding_only=enc)
            yield case, ["check", str(path)], source if enc else None
            continue

        def absurd_if(p, old, new):
            mag = si_magnitude(new)
            return quantity_like(old) and (mag is None and new in ("inf s", "-inf")
                                           or mag is not None and mag >= ABSURD_SPEC)
        tree, notes, absurd = mutate_tree(base, rng, absurd_if=absurd_if, ops=rng.choice([1, 1, 2, 3]))
        _write_json(path, tree)
        yield Case("spec", f"{source.name}: " + "; ".join(notes), absurd=absurd), \
            ["check", str(path)], None


def _dumps(tree: Any) -> str:
    """JSON text of any tree the mutators build (deep nests, ints of thousands of digits)."""
    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(max(limit, 20000))
    digits = sys.get_int_max_str_digits()
    sys.set_int_max_str_digits(0)
    try:
        return json.dumps(tree)
    finally:
        sys.set_int_max_str_digits(digits)
        sys.setrecursionlimit(limit)


def _write_json(path: Path, tree: Any) -> None:
    path.write_text(_dumps(tree), encoding="utf-8", errors="surrogatepass")


# --- scenes -----------------------------------------------------------------------------------


def scene_cases(rng: random.Random, count: int, tmp: Path) -> Iterator[tuple[Case, list[str], Path | None]]:
    import yaml

    spec = str(ROOT / "examples" / "specs" / "red_cube_left_of_mug.json")
    for i in range(count):
        source = rng.choice(SCENES)
        base = yaml.safe_load(source.read_text())
        as_json = rng.random() < 0.4
        path = tmp / f"scene{i}.{'json' if as_json else 'yaml'}"
        if rng.random() < 0.2:
            text = json.dumps(base) if as_json else yaml.safe_dump(base, sort_keys=False)
            data, what, enc = mutate_bytes(text, rng)
            path.write_bytes(data)
            ref = None
            if enc:
                ref = tmp / f"scene{i}-ref{path.suffix}"
                ref.write_text(text)
            yield (Case("scene", f"{source.name}: {what}", encoding_only=enc),
                   ["check", spec, "--scene", str(path)], ref)
            continue

        def absurd_if(p, old, new):
            if "yaw" in p or not isinstance(old, (int, float)) or isinstance(old, bool):
                return False
            mag = si_magnitude(new) if not isinstance(new, str) else None
            return mag is not None and mag >= ABSURD_SCENE
        tree, notes, absurd = mutate_tree(base, rng, absurd_if=absurd_if, ops=rng.choice([1, 1, 2]))
        if as_json:
            _write_json(path, tree)
        else:
            try:
                path.write_text(yaml.safe_dump(tree, sort_keys=False, allow_unicode=True),
                                encoding="utf-8", errors="surrogatepass")
            except (RecursionError, ValueError):
                _write_json(path.with_suffix(".json"), tree)
                path = path.with_suffix(".json")
        yield (Case("scene", f"{source.name}: " + "; ".join(notes), absurd=absurd),
               ["check", spec, "--scene", str(path)], None)


# --- instructions -----------------------------------------------------------------------------

_HUGE_TIMES = ["100000000", "1e308", "1e400", "10000000000000000000000000000000000000000",
               "9" * 400, "99999", "36000"]
_INSERTS = [
    "within {n} seconds", "for {n} seconds", "wait for {n} seconds", "no later than {n} s",
    "between {n} and {n} seconds", "then wait for 0 seconds", "between 5 and 5 seconds",
    "by at least {n} cm", "keeping {n} m above the other objects", "at most {n} cm/s",
]
_NOISE = ["\ud800", "\u200b", "🙂", "\u202e", "\x00", "名前", "  ", "!!!", "--help", "-x",
          "\n", "'", '"', "G[0,1](x>0)", "{\"kind\": \"avoid\"}", "  please  "]


def instructions() -> list[str]:
    import yaml

    items = yaml.safe_load((ROOT / "tests" / "planner" / "instructions.yaml").read_text())
    return [it["instruction"] for it in items if it.get("scene", "tabletop") == "tabletop"]


def instruction_cases(rng: random.Random, count: int) -> Iterator[tuple[Case, list[str], None]]:
    corpus = instructions()
    for _ in range(count):
        text = rng.choice(corpus)
        op = rng.randrange(6)
        absurd = False
        if op in (0, 1):
            n = rng.choice(_HUGE_TIMES)
            template = rng.choice(_INSERTS)
            phrase = template.format(n=n)
            # seconds, cm, m or cm/s: 1e4 of any of them is beyond the platform
            absurd = "{n}" in template and float(n) >= ABSURD_SPEC
            text = f"{text.rstrip('.')} {phrase}"
            what = phrase
        elif op == 2:
            words = text.split()
            words.insert(rng.randrange(len(words) + 1), rng.choice(_NOISE))
            text = " ".join(words)
            what = "noise word"
        elif op == 3:
            text = " and then ".join([text.rstrip(".")] * rng.choice([3, 30]))
            what = "repeated clauses"
        elif op == 4:
            text = re.sub(r"\d+", lambda m: rng.choice(_HUGE_TIMES + ["0", "-5", "0.0001"]), text)
            what = "numbers replaced"
            absurd = False  # the replaced number may be a distance in cm or a count
        else:
            cut = rng.randrange(len(text) + 1)
            text = text[:cut] + rng.choice(_NOISE) + text[cut:]
            what = "noise inserted"
        yield Case("instruction", f"{what}: {text[:80]!r}", absurd=absurd), \
            ["plan", "--", text], None


# --- traces -----------------------------------------------------------------------------------

FORMULAS = ["G[0,1](x >= -0.5)", "F[0,0.5](y > 0.9) & G[0,2](x > -1)", "x > 0",
            "G[0,0.2](x >= 0) | F[0,1](y < 0)"]


def trace_text(rng: random.Random, n: int = 80) -> str:
    rows = ["t,x,y"] + [f"{k * 0.05:.2f},{math.sin(k * 0.05 + rng.random()):.4f},"
                        f"{math.cos(k * 0.05):.4f}" for k in range(n)]
    return "\n".join(rows) + "\n"


_CELLS = ["nan", "inf", "-inf", "1e400", "9" * 400, "", "x", "\ud800", "1,2", "0x10", " 1 "]


def trace_cases(rng: random.Random, count: int, tmp: Path) -> Iterator[tuple[Case, list[str], Path | None]]:
    for i in range(count):
        text = trace_text(rng)
        formula = rng.choice(FORMULAS)
        as_json = rng.random() < 0.3
        suffix = ".json" if as_json else ".csv"
        path = tmp / f"trace{i}{suffix}"
        ref_path = tmp / f"trace{i}-ref{suffix}"
        if as_json:
            lines = [r.split(",") for r in text.strip().split("\n")]
            text = json.dumps({h: [float(r[j]) for r in lines[1:]] for j, h in enumerate(lines[0])})
        ref_path.write_text(text)
        op = rng.random()
        if op < 0.5:
            data, what, enc = mutate_bytes(text, rng)
            path.write_bytes(data)
            yield (Case("trace", f"{what} ({formula})", encoding_only=enc),
                   ["monitor", formula, str(path)], ref_path if enc else None)
            continue
        if as_json:
            data = json.loads(text)
            key = rng.choice(list(data))
            choice = rng.randrange(4)
            if choice == 0:
                data[key][rng.randrange(len(data[key]))] = 10 ** rng.choice([40, 400])
            elif choice == 1:
                data[key] = deep(rng.choice([80, 3000]))
            elif choice == 2:
                data[key] = data[key][: rng.randrange(3)]
            else:
                data = rng.choice([[], {}, [1, 2], "x", None, {"x": "1"}])
            _write_json(path, data)
            what = "json mutation"
        else:
            rows = text.strip().split("\n")
            k = rng.randrange(len(rows))
            cells = rows[k].split(",")
            cells[rng.randrange(len(cells))] = rng.choice(_CELLS)
            rows[k] = ",".join(cells)
            if rng.random() < 0.2:
                rows = rows[: rng.randrange(len(rows))]
            path.write_text("\n".join(rows) + "\n", encoding="utf-8", errors="surrogatepass")
            what = f"cell on line {k + 1}"
        extra = rng.choice([[], [], ["--json"], ["--dt", rng.choice(["0.05", "0", "-1", "nan",
                                                                     "inf", "1e-300"])],
                            ["--t", rng.choice(["-1", "10", "100000"])], ["--steps"],
                            ["--online"], ["--threshold", rng.choice(["nan", "1e308", "-1"])]])
        yield (Case("trace", f"{what} ({formula} {' '.join(extra)})"),
               ["monitor", formula, str(path), *extra], None)


# --- LLM replies ------------------------------------------------------------------------------


def reply_bodies(rng: random.Random, count: int) -> Iterator[tuple[Case, Any]]:
    """(case, content) where content is the reply's message content, any JSON type."""
    good = json.loads((ROOT / "examples" / "specs" / "red_cube_left_of_mug.json").read_text())
    for _ in range(count):
        op = rng.randrange(6)
        if op == 0:
            content = rng.choice([42, None, True, ["a"], {"content": 1}, good, 1e308])
            yield Case("llm", f"content {_short(content)}"), content
        elif op == 1:
            text = json.dumps(good).replace("8 cm", f"8 cm {SECRET}")
            yield Case("llm", "the key echoed in the reply"), text.replace(
                "pick up", f"Bearer {SECRET} pick up")
        elif op == 2:
            yield Case("llm", "deep nesting"), "[" * 3000 + "]" * 3000
        elif op == 3:
            yield Case("llm", "fenced, with prose"), (
                f"Sure! Here it is:\n```json\n{json.dumps(good)}\n```\nkey: {SECRET}")
        else:
            def absurd_if(p, old, new):
                mag = si_magnitude(new)
                return quantity_like(old) and (mag is None and new in ("inf s", "-inf")
                                               or mag is not None and mag >= ABSURD_SPEC)
            tree, notes, absurd = mutate_tree(good, rng, absurd_if=absurd_if, ops=rng.choice([1, 2]))
            yield Case("llm", "; ".join(notes), absurd=absurd), _dumps(tree)


def run_llm_case(server: Any, content: Any, tmp: Path, index: int) -> Result:
    """Plan with the LLM planner against ``server`` answering ``content`` once."""
    from stepstl.errors import StepError
    from stepstl.planner import PlanRequest
    from stepstl.planner.llm import ChatCache, LLMPlanner
    from stepstl.world import tabletop_scene

    sys.path.insert(0, str(ROOT))
    from tests.planner.chat_server import Scripted

    body = json.dumps({
        "id": "x", "object": "chat.completion", "created": 0, "model": "m",
        "choices": [{"index": 0, "finish_reason": "stop",
                     "message": {"role": "assistant", "content": content}}],
    }, ensure_ascii=True).encode()
    server.script(Scripted(body=body, headers={"Content-Type": "application/json"}))
    cache = ChatCache(tmp / f"cache{index}", "record")
    planner = LLMPlanner(model="fuzz-model", base_url=server.base_url, api_key=SECRET,
                         max_retries=0, max_rounds=1, timeout_s=5.0, cache=cache)
    instruction = json.loads((ROOT / "examples" / "specs" /
                              "red_cube_left_of_mug.json").read_text())["instruction"]
    request = PlanRequest(instruction, tabletop_scene())
    try:
        spec = planner.plan(request)
        code, out, err = 0, spec.to_json(), ""
    except StepError as exc:
        # the planner's errors as the CLI shows them (one line), and their repr for the key
        code, out, err = 2, repr(exc), f"stepstl: error: {' '.join(str(exc).split())}\n"
    except Exception as exc:  # noqa: BLE001 - an escaping exception is the crash we look for
        import traceback

        code, out, err = 99, "", "Traceback\n" + "".join(traceback.format_exception(exc))
    finally:
        planner.close()
    if planner.last_exchange is not None:
        out += "\n" + planner.last_exchange.transcript()
    for f in (tmp / f"cache{index}").rglob("*"):
        if f.is_file():
            out += "\n" + f.read_text(errors="replace")
    return Result(code, out, err)
