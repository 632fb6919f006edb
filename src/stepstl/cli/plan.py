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
``run`` refuses (exit 1, the issues on stderr, nothing executed) a plan that ``plan`` reports
invalid or inconsistent; ``--force`` runs an inconsistent (but valid) plan anyway, and says so.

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

from stepstl.cli.run import (
    _fresh_dir,
    add_perception_options,
    add_run_options,
    execute,
    exit_status,
    perceived,
    perception_line,
)

#: Size of the camera image sent to a VLM planner, (width, height).
IMAGE_SIZE = (640, 480)


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``plan`` and ``run`` commands."""
    p = subparsers.add_parser(
        "plan", help="formalize an instruction: task spec, validation and STL formulas",
        description="Turn an instruction into a task spec with System 2, validate it and print "
                    "the compiled STL formulas, without executing.")
    p.add_argument("instruction", help="the instruction, in quotes")
    p.add_argument("--scene", help="a simulator scenario (built-in name such as tabletop, or a "
                                   "scenario YAML), perceived after reset with --seed; or a scene "
                                   "YAML/JSON file, used as is (default: the built-in static "
                                   "tabletop scene)")
    p.add_argument("--seed", type=int, default=0, help="reset seed of a simulator --scene (0)")
    add_perception_options(p)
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
    p.add_argument("--llm-check", action="store_true",
                   help="also ask the LLM (--model/--base-url, with any --planner) whether each "
                        "compiled clause says what its words say; prints its findings")
    p.add_argument("--strict", action="store_true",
                   help="with --llm-check: findings (or a failed check) stop with exit code 1 "
                        "instead of being reported only")


def _make_planner(args: argparse.Namespace) -> Any:
    from stepstl.planner import make_planner

    if args.planner == "rules":
        return make_planner("rules")
    return make_planner("llm", **_llm_options(args))


def _llm_options(args: argparse.Namespace) -> dict[str, Any]:
    options: dict[str, Any] = {}
    if args.model:
        options["model"] = args.model
    if args.base_url:
        options["base_url"] = args.base_url
    if args.cache:
        from stepstl.planner.llm import ChatCache

        options["cache"] = ChatCache(args.cache, args.cache_mode)
    return options


def _llm_check(args: argparse.Namespace, planner: Any, plan: Any, scene: Any,
               findings: list[Any] | None = None) -> bool:
    """Run ``--llm-check`` on ``plan`` and print its findings; False when ``--strict`` stops.

    The findings are also appended to ``findings`` when given (for ``--json``).
    """
    if not args.llm_check:
        return True
    from stepstl.errors import LLMError
    from stepstl.planner.llm import LLMPlanner, llm_consistency_check
    from stepstl.spec import format_issues

    try:
        reviewer = planner if isinstance(planner, LLMPlanner) else LLMPlanner(**_llm_options(args))
        found = llm_consistency_check(reviewer)(plan, scene)
    except LLMError as exc:
        print(f"llm check: not run: {exc}", file=sys.stderr)
        return not args.strict
    if findings is not None:
        findings.extend(found)
    print(f"llm check: {format_issues(found) if found else 'no findings'}")
    if found and args.strict:
        print("llm check: --strict: stopping on its findings", file=sys.stderr)
        return False
    return True


def _scene(args: argparse.Namespace) -> tuple[Any, Any, dict[str, Any]]:
    """``(scene, env or None, perception info)`` for ``plan``'s ``--scene``."""
    from stepstl.errors import ScenarioError, SceneError
    from stepstl.world import Scene, tabletop_scene

    name = args.scene
    if name is None:
        return tabletop_scene(), None, {"mode": "static", "scene": "tabletop"}
    from stepstl.sim.scenario import builtin_scenarios

    if name not in builtin_scenarios():
        try:
            return Scene.load(name), None, {"mode": "file", "scene": name}
        except SceneError as scene_error:
            from stepstl.sim.scenario import load_scenario

            try:
                load_scenario(name)
            except ScenarioError:
                raise scene_error from None
    from stepstl.sim import make_env

    env = make_env(name, control="velocity")
    env.reset(seed=args.seed)
    loop_env, scene, info = perceived(env, args)
    return scene, loop_env, info


def _camera_image(env: Any, args: argparse.Namespace) -> Any:
    """``() -> (H, W, 3) uint8`` rendering ``--camera`` now, for a VLM planner; else None."""
    if env is None or args.planner != "llm":
        return None
    camera = args.camera

    def image() -> Any:
        return env.camera_frame(camera, IMAGE_SIZE).rgb

    return image


def _image(env: Any, args: argparse.Namespace) -> Any:
    """The current ``--camera`` image for a VLM planner (None for the rules planner)."""
    source = _camera_image(env, args)
    return None if source is None else source()


def _plan(args: argparse.Namespace) -> int:
    from stepstl.compiler import check_consistency, compile_plan
    from stepstl.errors import PlannerError
    from stepstl.planner import PlanRequest
    from stepstl.spec import format_issues, validate

    scene, env, info = _scene(args)
    try:
        request = PlanRequest(args.instruction, scene, image=_image(env, args))
        planner = _make_planner(args)
        try:
            spec = planner.plan(request)
        except PlannerError as exc:
            if args.json:
                print(json.dumps({"ok": False, "error": str(exc), "perception": info}, indent=2))
                return 2
            raise
    finally:
        if env is not None:
            env.close()
    issues = validate(spec, request.catalog, scene)
    plan = None if issues else compile_plan(spec, request.catalog, scene)
    if plan is not None:
        issues = check_consistency(plan, scene)
    checked, findings = True, []
    if plan is not None and args.llm_check:
        if args.json:  # keep stdout one JSON object: the printed findings go to stderr
            import contextlib

            with contextlib.redirect_stdout(sys.stderr):
                checked = _llm_check(args, planner, plan, scene, findings)
        else:
            checked = _llm_check(args, planner, plan, scene, findings)
    if args.json:
        print(json.dumps({
            "ok": not issues, "spec": spec.model_dump(mode="json"),
            "issues": [i.to_dict() for i in issues],
            "formulas": [] if plan is None else [str(s.formula) for s in plan.subtasks],
            "perception": info,
            **({"llm_check": [i.to_dict() for i in findings]} if args.llm_check else {}),
        }, indent=2))
        return 1 if issues or not checked else 0
    if env is not None:
        print(perception_line(info))
    print(spec.to_json())
    print(f"validation: {format_issues(issues)}")
    if plan is not None:
        _print_formulas(plan)
    return 1 if issues or not checked else 0


def _print_formulas(plan: Any) -> None:
    for sub in plan.subtasks:
        print(f"[{sub.index}] {sub.skill} ({sub.executor}): {sub.description}")
        print(f"    {sub.formula}")
        for c in sub.clauses:
            # what the geometry added to a keep-out, and a target a band or region chose
            if c.kind == "avoid" or (c.kind == "goal" and "no offset given" in c.reading):
                print(f"    {c.kind}: {c.reading}")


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
    from stepstl.spec import format_issues, validate

    if args.max_steps < 1:
        raise SpecError(f"--max-steps must be >= 1, got {args.max_steps}")
    if args.max_recalls < 0:
        raise SpecError(f"--max-recalls must be >= 0, got {args.max_recalls}")
    planner = _make_planner(args)
    out = Path(args.out) if args.out else _default_out(args.instruction)
    env = make_env(args.scene, control="velocity")
    try:
        env.reset(seed=args.seed)
        loop_env, scene, info = perceived(env, args)
        request = PlanRequest(args.instruction, scene, image=_image(loop_env, args))
        spec = planner.plan(request)
        print(f"instruction: {args.instruction}")
        print(f"planner: {planner.name}")
        invalid = validate(spec, request.catalog, scene)
        if invalid:
            # what `stepstl plan` reports with exit 1; a spec that does not validate has no plan
            # to run, --force or not
            print(f"validation: {format_issues(invalid)}", file=sys.stderr)
            print("stepstl run: the task spec does not validate (issues above); nothing was "
                  "executed. Rephrase the instruction.", file=sys.stderr)
            return 1
        plan = compile_plan(spec, request.catalog, scene)
        # a start pose inside a keep-out zone: reported now, and the plan leaves it first
        spec, started = leave_start_zones(spec, plan, scene, env.robot_state(), request.catalog)
        for v in started:
            print(f"start state: {v.text()}")
        if started:
            plan = compile_plan(spec, request.catalog, scene)
        issues = check_consistency(plan, scene)
        print(perception_line(info))
        _print_formulas(plan)
        if issues:
            print(f"consistency: {format_issues(issues)}", file=sys.stderr)
            if not args.force:
                print("stepstl run: the plan is inconsistent (issues above), as `stepstl plan` "
                      "reports it; nothing was executed. Fix the instruction, or pass --force "
                      "to run it anyway.", file=sys.stderr)
                return 1
            print("stepstl run: --force: executing the plan despite the consistency issues "
                  "above; its outcome is not what the instruction asked for.", file=sys.stderr)
        if not _llm_check(args, planner, plan, scene):
            return 1
        _fresh_dir(out, args.force)
        (out / "spec.json").write_text(spec.to_json() + "\n", encoding="utf-8")
        replanner = Replanner(planner, request, spec, image=_camera_image(loop_env, args))
        episode = execute(plan, loop_env, scene, out, args, recall=replanner, perception=info)
        if replanner.attempts:
            (out / "replans.json").write_text(
                json.dumps([a.to_dict() for a in replanner.attempts], indent=2) + "\n",
                encoding="utf-8")
    finally:
        env.close()
    return exit_status(episode)

