"""``stepstl run-spec``: execute a hand-written task spec in simulation and write a run report.

The spec is compiled against the scene of the simulator scenario given by ``--scene`` (a
built-in scenario name such as ``tabletop`` or a scenario YAML path) after the environment is
reset with ``--seed``; entity names in the spec must be the scenario's. By default that scene
is *perceived* (``--perception camera``): rendered RGB-D, the segmentation channel and the
label channel through :mod:`stepstl.perception`, from ``--camera`` (front), re-perceived every
``--perception-every`` steps during execution (:class:`stepstl.perception.PerceivedEnv`);
``--perception truth`` plans and re-binds on the simulator's ground-truth poses instead. The
report folder gets ``history.jsonl``, ``perception.json`` (mode, camera, rate and every
update with its errors against ground truth), ``trajectory.png``, ``robustness.png``,
``video.mp4`` (front camera, unless ``--no-video``) and ``index.html`` linking them.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
from pathlib import Path
from typing import Any, Self

HISTORY_JSONL = "history.jsonl"
VIDEO_MP4 = "video.mp4"
#: Exit status of a run stopped by Ctrl-C / SIGTERM (128 + SIGINT, the shells' convention).
EXIT_INTERRUPTED = 130
PERCEPTION_JSON = "perception.json"


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``run-spec`` command."""
    p = subparsers.add_parser(
        "run-spec", help="run a task spec in simulation and write a report",
        description="Compile a task spec against a simulator scenario, run it with STL-guided "
                    "MPC and write the history, plots, a video and an HTML report into --out.")
    p.add_argument("spec", help="task spec (JSON)")
    p.add_argument("--scene", default="tabletop",
                   help="simulator scenario: built-in name or YAML path (tabletop); the spec "
                        "is compiled against its live scene after reset")
    p.add_argument("--out", required=True, help="report folder (must be new or empty)")
    add_run_options(p)
    p.set_defaults(func=_run_spec)


def add_run_options(p: argparse.ArgumentParser) -> None:
    """The options every simulated run takes (``run-spec`` and ``run``)."""
    p.add_argument("--force", action="store_true",
                   help="write into a non-empty --out; and execute a plan with consistency "
                        "issues (stepstl run refuses one without it)")
    p.add_argument("--seed", type=int, default=0, help="environment reset seed (0)")
    p.add_argument("--max-steps", type=int, default=600,
                   help="step budget of each subtask before a timeout (600)")
    p.add_argument("--no-video", action="store_true", help="do not render the front camera")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--policy", action="append", default=[], metavar="SKILL=CHECKPOINT",
                   help="bind a trained policy checkpoint to a skill (e.g. pick=policy.pt): "
                        "its subtasks run the policy, monitored by STL, switching to MPC when a "
                        "safety clause's margin falls below --switch-threshold; repeatable. "
                        "Without it a subtask that names the policy executor runs MPC, with a "
                        "notice")
    p.add_argument("--switch-threshold", type=float, default=0.025, metavar="METRES",
                   help="safety margin (m) below which MPC takes over from a policy (0.025)")
    add_perception_options(p)


def add_perception_options(p: argparse.ArgumentParser) -> None:
    """``--perception``, ``--camera`` and ``--perception-every`` (simulated scenes)."""
    p.add_argument("--perception", choices=("camera", "truth"), default="camera",
                   help="where the scene comes from: rendered RGB-D through the perception "
                        "pipeline (camera, default) or the simulator's ground truth (truth)")
    p.add_argument("--camera", choices=("front", "top", "wrist"), default="front",
                   help="camera perceived from and sent to a VLM planner (front)")
    p.add_argument("--perception-every", type=int, default=10, metavar="N",
                   help="control steps between perception updates while executing (10)")


def perceived(env: Any, args: argparse.Namespace) -> tuple[Any, Any, dict[str, Any]]:
    """``(loop_env, scene, info)`` for an environment already reset, per ``--perception``.

    With ``camera`` the loop gets a :class:`~stepstl.perception.PerceivedEnv` and the scene is
    its first perceived scene; with ``truth`` the environment itself and its ground truth.
    ``info`` describes the choice for the report and the spec output.
    """
    from stepstl.errors import PerceptionError

    mode = getattr(args, "perception", "truth")
    camera = getattr(args, "camera", "front")
    if mode == "truth":
        return env, env.observe(), {"mode": "truth"}
    from stepstl.perception import PerceivedEnv, PerceptionConfig, pose_errors

    every = getattr(args, "perception_every", 10)
    if every < 1:
        raise PerceptionError(f"--perception-every must be >= 1 step, got {every}")
    penv = PerceivedEnv(env, PerceptionConfig(camera=camera, every=every))
    penv.start()
    scene = penv.observe()
    truth = env.observe()
    missing = [n for n in truth.names if n not in scene]
    errors = pose_errors(scene, truth)
    size = list(penv.perception_config.image_size)
    info = {"mode": "camera", "camera": camera, "image_size": size,
            "every": every, "entities": list(scene.names), "not_seen": missing,
            "initial_errors_m": {k: round(v, 5) for k, v in errors.items()},
            "initial_truth": _poses(truth)}
    return penv, scene, info


def perception_line(info: dict[str, Any]) -> str:
    """One line saying where the scene came from."""
    if info.get("mode") != "camera":
        return "perception: truth (simulator ground truth)"
    errs = info.get("initial_errors_m") or {}
    worst = max(errs.values()) if errs else float("nan")
    text = (f"perception: camera {info['camera']} {info['image_size'][0]}x{info['image_size'][1]}"
            f", every {info['every']} steps; {len(info['entities'])} entities, largest "
            f"position error {worst * 1000:.1f} mm")
    if info.get("not_seen"):
        text += f"; not seen: {', '.join(info['not_seen'])}"
    return text


class _Progress:
    """Executor proxy: updates the progress bar with the subtask and step it is asked about."""

    def __init__(self, inner: Any, bar: Any, n_subtasks: int, max_steps: int) -> None:
        self.inner, self.bar, self.n, self.max_steps = inner, bar, n_subtasks, max_steps
        self._current: int | None = None

    def start(self, subtask, formula, past) -> None:
        if self.bar is not None and subtask.index != self._current:
            self._current = subtask.index
            self.bar.set_description(f"subtask {subtask.index + 1}/{self.n} {subtask.skill}")
        self.inner.start(subtask, formula, past)

    def act(self, scene, state, subtask, k):
        action = self.inner.act(scene, state, subtask, k)
        if self.bar is not None:
            self.bar.set_postfix_str(f"subtask step {k + 1}/{self.max_steps}", refresh=False)
            self.bar.update(1)
        return action

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)


class _Filmed:
    """Env proxy: forwards the loop's calls and hands every step to the video recorder."""

    def __init__(self, env: Any, video: Any) -> None:
        self.env, self.video = env, video

    def reset(self, *, seed=None, options=None):
        return self.env.reset(seed=seed, options=options)

    def step(self, action):
        out = self.env.step(action)
        if self.video is not None:
            self.video.on_step(out[0], action)
        return out

    def observe(self):
        return self.env.observe()

    def robot_state(self):
        return self.env.robot_state()


class Interrupts:
    """Ctrl-C and SIGTERM during a run: the first asks the loop to stop at its next step (the
    history is flushed, the report written for what ran, exit status 130); a second one exits
    at once with 130. Calling the object says whether a stop was asked for (the loop's
    ``stop``). Outside the main thread (where signals cannot be caught) it does nothing."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.count = 0
        self._previous: dict[int, Any] = {}

    def __enter__(self) -> Self:
        if threading.current_thread() is threading.main_thread():
            for sig in self.SIGNALS:
                self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous = {}

    def _handle(self, signum: int, frame: Any) -> None:
        self.count += 1
        if self.count > 1:
            os._exit(EXIT_INTERRUPTED)  # the history file is flushed record by record
        print(f"{signal.Signals(signum).name}: stopping at the next step and writing the "
              "report (again to quit at once)", file=sys.stderr, flush=True)

    def __call__(self) -> bool:
        return self.count > 0


def exit_status(episode: Any) -> int:
    """0 succeeded, 1 failed, 130 interrupted."""
    if episode.status.value == "interrupted":
        return EXIT_INTERRUPTED
    return 0 if episode.succeeded else 1
def _poses(scene: Any) -> dict[str, list[float]]:
    """``{name: [x, y, z, yaw]}``."""
    return {e.name: [*e.pose.position, e.pose.yaw] for e in scene.entities}


SETTLE_S = 1.0  #: seconds the world runs on after the episode for ``settled_truth``


def _write_perception(path: Path, info: dict[str, Any], env: Any) -> None:
    """``perception.json``: the info, every update, and the true poses at the end.

    Poses are ``[x, y, z, yaw]``. ``final_truth`` is the simulator's poses at the episode's
    last step (an object just
    released may still be falling); ``settled_truth`` after the arm held still with the
    gripper open for :data:`SETTLE_S` more seconds (not recorded in the history or video),
    i.e. where things came to rest.
    """
    import json
    import statistics

    import numpy as np

    data = dict(info)
    updates = [u.to_dict() for u in getattr(env, "updates", ())]
    if updates:
        errs = [e for u in updates for e in u["errors"].values()]
        data["errors_m"] = {"median": round(statistics.median(errs), 5),
                            "max": round(max(errs), 5)} if errs else {}
        data["updates"] = updates
    sim = getattr(env, "env", env)
    data["final_truth"] = _poses(sim.observe())
    hold = (np.array([*sim.tcp_pose()[0], sim.tcp_pose()[1], 0.084])
            if sim.config.control == "position" else np.array([0.0, 0.0, 0.0, 0.0, 0.084]))
    for _ in range(round(SETTLE_S / sim.config.dt)):
        sim.step(hold)
    data["settled_truth"] = _poses(sim.observe())
    path.write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")


def _fresh_dir(out: Path, force: bool) -> None:
    import os

    from stepstl.errors import OutputExistsError, OutputPathError

    if out.exists() and not out.is_dir():
        raise OutputExistsError(f"--out {str(out)!r} is a file; give a folder path")
    if out.is_dir() and any(out.iterdir()) and not force:
        raise OutputExistsError(
            f"--out {str(out)!r} exists and is not empty; choose another folder, delete it, "
            "or pass --force to write into it")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:  # a parent is a file, no permission, read-only file system
        blocker = next((p for p in out.parents if p.exists() and not p.is_dir()), None)
        why = (f"{str(blocker)!r} is a file, not a folder" if blocker is not None
               else exc.strerror or str(exc))
        raise OutputPathError(f"cannot create --out {str(out)!r}: {why}; give a folder path "
                              "you can write to") from None
    if not os.access(out, os.W_OK | os.X_OK):
        raise OutputPathError(f"cannot write into --out {str(out)!r}: permission denied; give "
                              "a folder path you can write to")


def execute(plan: Any, env: Any, scene: Any, out: Path, args: argparse.Namespace,
            recall: Any = None, perception: dict[str, Any] | None = None) -> Any:
    """Run ``plan`` in ``env`` (already reset) with MPC and the monitor, and write the report.

    ``args`` supplies ``force``, ``seed``, ``max_steps``, ``no_video``, ``quiet`` (and
    optionally ``max_recalls``); ``recall``
    is the recall handler (a :class:`stepstl.runtime.Replanner` for ``stepstl run``);
    ``perception`` is the info of :func:`perceived`, written with the updates of a
    :class:`~stepstl.perception.PerceivedEnv` into ``perception.json``. Prints the outcome per
    subtask and the files written; returns the episode. Ctrl-C / SIGTERM stop the run at the
    next step (see :class:`Interrupts`): the report then covers what ran.
    """
    from stepstl.errors import require_package
    from stepstl.runtime import RunConfig, read_history, run
    from stepstl.runtime.report import write_report

    video = None
    if not args.no_video:
        from stepstl.sim.recorder import VideoRecorder

        video = VideoRecorder(env, cameras=("front",), size=(320, 240), every=2)
        video.capture()
    bar = None
    if not args.quiet:
        tqdm = require_package("tqdm", extra="sim", purpose="the progress bar")
        bar = tqdm.tqdm(total=None, file=sys.stderr, leave=True,
                        bar_format="{desc}: {n_fmt} steps [{elapsed}, {rate_fmt}{postfix}]",
                        unit="step", disable=not sys.stderr.isatty())
    history = out / HISTORY_JSONL
    config = RunConfig(history_path=history, overwrite=args.force, max_steps=args.max_steps,
                       max_recalls=getattr(args, "max_recalls", RunConfig.max_recalls))
    plan, executors, switches = policy_executors(plan, env, args)
    executors = {name: _Progress(ex, bar, len(plan.subtasks), args.max_steps)
                 for name, ex in executors.items()}
    with Interrupts() as stop:  # kept until the report is written: a second signal quits
        try:
            episode = run(plan, _Filmed(env, video), executors, config=config,
                          seed=args.seed, reset=False, recall=recall, stop=stop,
                          switches=switches)
        finally:
            if bar is not None:
                bar.close()
        video_path = None
        if video is not None:
            video_path = video.save(out / VIDEO_MP4, overwrite=args.force)
        page = write_report(out, episode.plan, scene, read_history(history), episode,
                            video_path=video_path, history_path=history, overwrite=args.force)
    print(f"{episode.status.value}: {episode.steps} steps; report {page}")
    for o in episode.outcomes:
        print(f"  subtask {o.index} {o.skill}: {o.status.value} (steps {o.start_step}-"
              f"{o.end_step}, robustness {o.robustness:.4g})")
    for e in episode.events:
        if e.kind.value == "settled":
            print(f"  settled: every object at rest {episode.settle_steps * plan.dt:.2f} s "
                  "after the last subtask; the finished goals hold there")
        if e.kind.value in ("switch", "fallback"):
            print(f"  {e.kind.value} at step {e.step}: {e.detail}")
        if e.kind.value == "replan":
            print(f"  replanned at step {e.step}: {e.detail}")
            for r in e.data.get("revisions", []):
                print(f"    {r['path']}: {r['old']} -> {r['new']} ({r['reason']})")
    if episode.feedback is not None:
        print(f"  feedback: {episode.feedback.text()}")
    if perception is not None:
        _write_perception(out / PERCEPTION_JSON, perception, env)
    for p in sorted(out.iterdir()):
        print(f"  {p.name}")
    return episode


def parse_policies(specs: list[str]) -> dict[str, str]:
    """``--policy SKILL=CHECKPOINT`` values -> ``{skill: path}``.

    Raises:
        SpecError: a value without ``=``, an unknown skill, or a skill bound twice.
    """
    from stepstl.errors import SpecError
    from stepstl.skills import default_catalog

    skills = default_catalog().names
    out: dict[str, str] = {}
    for text in specs:
        skill, sep, path = text.partition("=")
        skill, path = skill.strip(), path.strip()
        if not sep or not skill or not path:
            raise SpecError(f"--policy expects SKILL=CHECKPOINT, e.g. pick=policy.pt; got "
                            f"{text!r}")
        if skill not in skills:
            raise SpecError(f"--policy {text!r}: no skill {skill!r}; skills: "
                            f"{', '.join(sorted(skills))}")
        if skill in out:
            raise SpecError(f"--policy binds skill {skill!r} twice; give one checkpoint each")
        out[skill] = path
    return out


def policy_executors(plan: Any, env: Any, args: argparse.Namespace) -> tuple[Any, dict, Any]:
    """``(plan, executors, switches)`` for a run: MPC, plus one
    :class:`~stepstl.policy.executor.PolicyExecutor` per ``--policy`` binding with plan-derived
    switching (:mod:`stepstl.runtime.switching`). Prints a notice for every subtask whose named
    executor is not available (MPC runs it; the history records a ``fallback`` event)."""
    from stepstl.runtime import MpcExecutor
    from stepstl.runtime.switching import (
        RecoveryMpc,
        SwitchConfig,
        bind_policies,
        is_policy,
        plan_switching,
    )

    bound = parse_policies(getattr(args, "policy", []) or [])
    mpc = MpcExecutor(dt=plan.dt)
    executors: dict[str, Any] = {"mpc": mpc}
    switches = None
    if bound:
        from stepstl.policy.executor import PolicyExecutor
        from stepstl.policy.train import load_policy
        from stepstl.sim.policy_eval import SimSensors

        sim = getattr(env, "env", env)
        plan = bind_policies(plan, bound)
        for skill, path in bound.items():
            policy = load_policy(path)
            executors[f"policy:{skill}"] = PolicyExecutor(policy, SimSensors(sim))
            print(f"policy for {skill}: {path} (cameras {', '.join(policy.cameras)}, "
                  f"data set {policy.meta.get('dataset', {}).get('digest', '?')[:12]})")
        plan, switches = plan_switching(plan, SwitchConfig(threshold=args.switch_threshold))
        executors["mpc"] = RecoveryMpc(mpc)
    for sub in plan.subtasks:
        if sub.executor not in executors:
            hint = (f"; pass --policy {sub.skill}=CHECKPOINT to run a trained policy"
                    if is_policy(sub.executor) else "")
            print(f"notice: subtask {sub.index} ({sub.skill}) names executor "
                  f"{sub.executor!r}, which is not available: MPC runs it{hint}")
        elif is_policy(sub.executor):
            print(f"subtask {sub.index} ({sub.skill}) runs {sub.executor}, switching to MPC "
                  f"below a {args.switch_threshold:g} m safety margin")
    return plan, executors, switches


def _run_spec(args: argparse.Namespace) -> int:
    from stepstl.compiler import compile_plan
    from stepstl.errors import SpecError
    from stepstl.sim import make_env
    from stepstl.skills import default_catalog

    if args.max_steps < 1:
        raise SpecError(f"--max-steps must be >= 1, got {args.max_steps}")
    from stepstl.textio import read_text

    text = read_text(args.spec, f"task spec {args.spec!r}", SpecError)
    out = Path(args.out)
    _fresh_dir(out, args.force)

    env = make_env(args.scene, control="velocity")
    try:
        env.reset(seed=args.seed)
        loop_env, scene, info = perceived(env, args)
        print(perception_line(info))
        plan = compile_plan(text, default_catalog(), scene)
        episode = execute(plan, loop_env, scene, out, args, perception=info)
    finally:
        env.close()
    return exit_status(episode)
