"""``stepstl plan`` and ``stepstl run``: from an instruction to a task spec, and to the arm.

Examples::

    stepstl plan "Within 5 to 8 seconds, put the red cube 8 cm left of the pink mug while avoiding the stove"
    stepstl plan "stack red on green on blue" --scene src/stepstl/world/scenes/tabletop.yaml --json
    stepstl run "Within 5 to 8 seconds, put the red cube 8 cm left of the pink mug while avoiding the stove" --scene tabletop

``plan`` prints the task spec (JSON with ``--json``), the validation result and the compiled
formulas without executing anything (exit 0 when the spec validates and is consistent, 1 when
there are issues, 2 when the instruction cannot be formalized). ``run`` plans against the live
scene of a simulator scenario, prints the subtasks and their formulas, executes them with the
STL monitor and System 2 replanning on recalls, and writes the run report (history, plots,
video, HTML) into ``--out`` (default ``runs/<instruction words>``, never an existing folder).

``--planner rules`` (default) is the offline formalizer; ``--planner llm`` talks to an
OpenAI-compatible endpoint (``--model``/``STEPSTL_LLM_MODEL``, ``--base-url``/
``OPENAI_BASE_URL``, key in ``OPENAI_API_KEY``), optionally through a record/replay cache.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path
from typing import Any

from stepstl.cli.run import _fresh_dir, add_run_options, execute


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``plan`` and ``run`` commands."""
    p = subparsers.add_parser(
        "plan", help="formalize an instruction: task spec, validation and STL formulas",
        description="Turn an instruction into a task spec with System 2, validate it and print "
                    "the compiled STL formulas, without executing.")
    p.add_argument("instruction", help="the instruction, in quotes")
    p.add_argument("--scene", help="scene YAML/JSON file, or 'tabletop' (default: the built-in "
                                   "tabletop scene)")
    _planner_options(p)
    p.add_argument("--json", action="store_true",
                   help="print one JSON object: spec, issues, formulas")
    p.set_defaults(func=_plan)

    r = subparsers.add_parser(
        "run", help="plan an instruction and execute it in simulation, with replanning",
        description="Plan an instruction against a simulator scenario's live scene, execute it "
                    "with STL-guided MPC and online monitoring (recalls go back to the planner) "
                    "and write a run report.")
    r.add_argument("instruction", help="the instruction, in quotes")
    r.add_argument("--scene", default="tabletop",
                   help="simulator scenario: built-in name or YAML path (tabletop)")
    _planner_options(r)
    r.add_argument("--out", help="report folder (default: runs/<instruction words>, made unique)")
    add_run_options(r)
    r.add_argument("--max-recalls", type=int, default=3,
                   help="replanning budget: recalls after failures put to the planner (3)")
    r.set_defaults(func=_run)


def _planner_options(p: argparse.ArgumentParser) -> None:
    from stepstl.planner.base import planner_names

    p.add_argument("--planner", choices=planner_names(), default="rules",
                   help="System 2: the offline formalizer (rules, default) or an LLM/VLM")
    p.add_argument("--model", help="LLM model name (env STEPSTL_LLM_MODEL)")
    p.add_argument("--base-url", help="OpenAI-compatible endpoint, e.g. "
                                      "http://localhost:8000/v1 (env OPENAI_BASE_URL)")
    p.add_argument("--cache", help="record/replay cache folder for LLM calls")
    p.add_argument("--cache-mode", choices=("auto", "record", "replay", "off"), default="auto",
                   help="how --cache is used (auto: reuse hits, record misses)")


def _make_planner(args: argparse.Namespace) -> Any:
    from stepstl.planner import make_planner

    if args.planner == "rules":
        return make_planner("rules")
    options: dict[str, Any] = {}
    if args.model:
        options["model"] = args.model
    if args.base_url:
        options["base_url"] = args.base_url
    if args.cache:
        from stepstl.planner.llm import ChatCache

        options["cache"] = ChatCache(args.cache, args.cache_mode)
    return make_planner("llm", **options)


def _scene(name: str | None) -> Any:
    from stepstl.world import Scene, tabletop_scene

    if name is None or name == "tabletop":
        return tabletop_scene()
    return Scene.load(name)


def _plan(args: argparse.Namespace) -> int:
    from stepstl.compiler import check_consistency, compile_plan
    from stepstl.errors import PlannerError
    from stepstl.planner import PlanRequest
    from stepstl.spec import format_issues, validate

    scene = _scene(args.scene)
    request = PlanRequest(args.instruction, scene)
    try:
        spec = _make_planner(args).plan(request)
    except PlannerError as exc:
        if args.json:
            print(json.dumps({"ok": False, "error": str(exc)}, indent=2))
            return 2
        raise
    issues = validate(spec, request.catalog, scene)
    plan = None if issues else compile_plan(spec, request.catalog, scene)
    if plan is not None:
        issues = check_consistency(plan, scene)
    if args.json:
        print(json.dumps({
            "ok": not issues, "spec": spec.model_dump(mode="json"),
            "issues": [i.to_dict() for i in issues],
            "formulas": [] if plan is None else [str(s.formula) for s in plan.subtasks],
        }, indent=2))
        return 1 if issues else 0
    print(spec.to_json())
    print(f"validation: {format_issues(issues)}")
    if plan is not None:
        _print_formulas(plan)
    return 1 if issues else 0


def _print_formulas(plan: Any) -> None:
    for sub in plan.subtasks:
        print(f"[{sub.index}] {sub.skill} ({sub.executor}): {sub.description}")
        print(f"    {sub.formula}")


def _default_out(instruction: str) -> Path:
    words = re.findall(r"[a-z0-9]+", instruction.lower())[:8] or ["run"]
    base = Path("runs") / "-".join(words)
    out, n = base, 2
    while out.exists():
        out = base.with_name(f"{base.name}-{n}")
        n += 1
    return out


def _run(args: argparse.Namespace) -> int:
    from stepstl.compiler import check_consistency, compile_plan
    from stepstl.errors import SpecError
    from stepstl.planner import PlanRequest
    from stepstl.runtime import Replanner
    from stepstl.runtime.start import leave_start_zones
    from stepstl.sim import make_env
    from stepstl.spec import format_issues

    if args.max_steps < 1:
        raise SpecError(f"--max-steps must be >= 1, got {args.max_steps}")
    if args.max_recalls < 0:
        raise SpecError(f"--max-recalls must be >= 0, got {args.max_recalls}")
    planner = _make_planner(args)
    out = Path(args.out) if args.out else _default_out(args.instruction)
    env = make_env(args.scene, control="velocity")
    try:
        env.reset(seed=args.seed)
        scene = env.observe()
        request = PlanRequest(args.instruction, scene)
        spec = planner.plan(request)
        plan = compile_plan(spec, request.catalog, scene)
        # a start pose inside a keep-out zone: reported now, and the plan leaves it first
        spec, started = leave_start_zones(spec, plan, scene, env.robot_state(), request.catalog)
        if started:
            plan = compile_plan(spec, request.catalog, scene)
        issues = check_consistency(plan, scene)
        print(f"instruction: {args.instruction}")
        for v in started:
            print(f"start state: {v.text()}")
        print(f"planner: {planner.name}")
        _print_formulas(plan)
        if issues:
            print(f"consistency: {format_issues(issues)}", file=sys.stderr)
        _fresh_dir(out, args.force)
        (out / "spec.json").write_text(spec.to_json() + "\n", encoding="utf-8")
        replanner = Replanner(planner, request, spec)
        episode = execute(plan, env, scene, out, args, recall=replanner)
        if replanner.attempts:
            (out / "replans.json").write_text(
                json.dumps([a.to_dict() for a in replanner.attempts], indent=2) + "\n",
                encoding="utf-8")
    finally:
        env.close()
    return 0 if episode.succeeded else 1

