"""``stepstl check`` and ``stepstl compile``: validate a task spec, or compile it to STL.

Examples::

    stepstl check examples/specs/red_cube_left_of_mug.json --scene src/stepstl/world/scenes/tabletop.yaml
    stepstl compile examples/specs/red_cube_left_of_mug.json --scene src/stepstl/world/scenes/tabletop.yaml
    stepstl compile examples/specs/red_cube_left_of_mug.json --json

Exit codes: 0 ok, 1 issues found, 2 unusable input (missing file, bad scene).
"""

from __future__ import annotations

import argparse
import json
import sys


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``check`` and ``compile`` commands."""
    for name, fn, help_text in (
        ("check", _check, "validate a task spec and check the compiled plan's consistency"),
        ("compile", _compile, "compile a task spec and print each subtask's STL formula"),
    ):
        p = subparsers.add_parser(name, help=help_text, description=help_text)
        p.add_argument("spec", help="task spec JSON file")
        p.add_argument("--scene", help="scene YAML/JSON file (default: the built-in tabletop)")
        p.add_argument("--json", action="store_true", help="machine-readable JSON output")
        if name == "compile":
            p.add_argument("--explain", action="store_true",
                           help="also print each clause with its provenance and the channels")
        p.set_defaults(func=fn)


def _load(args: argparse.Namespace):
    from stepstl.errors import SpecError
    from stepstl.world import Scene, tabletop_scene

    scene = Scene.load(args.scene) if args.scene else tabletop_scene()
    from stepstl.textio import read_text

    return read_text(args.spec, f"task spec {args.spec!r}", SpecError), scene


def _check(args: argparse.Namespace) -> int:
    from stepstl.compiler import check_consistency, compile_plan
    from stepstl.skills import default_catalog
    from stepstl.spec import format_issues, validate

    text, scene = _load(args)
    catalog = default_catalog()
    issues = validate(text, catalog, scene)
    if not issues:
        issues = check_consistency(compile_plan(text, catalog, scene), scene)
    if args.json:
        print(json.dumps({"ok": not issues, "issues": [i.to_dict() for i in issues]}, indent=2))
    else:
        print(format_issues(issues))
    return 1 if issues else 0


def _compile(args: argparse.Namespace) -> int:
    from stepstl.compiler import compile_plan
    from stepstl.errors import SpecError
    from stepstl.skills import default_catalog

    text, scene = _load(args)
    try:
        plan = compile_plan(text, default_catalog(), scene)
    except SpecError as exc:
        if args.json:
            print(json.dumps({"ok": False, "issues": [i.to_dict() for i in exc.issues]}, indent=2))
        else:
            print(str(exc), file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps(plan.to_dict(), indent=2))
    elif args.explain:
        print(plan.text())
    else:
        for sub in plan.subtasks:
            print(f"[{sub.index}] {sub.skill}: {sub.description}")
            print(f"    {sub.formula}")
    return 0
