"""RQ2 in simulation: a learned pick policy monitored by STL, switching to MPC on robustness.

``stepstl eval rq2 --policy policy.pt --trials 30 --seed 0 --out DIR``. Every trial resets the
``chest_obstacle`` scenario with its seed (the cube, the chest and the obstacle on the approach
path drawn within the scenario's ranges), plans :data:`INSTRUCTION` with the offline formalizer
and runs one arm:

- ``switching``: the policy runs the pick, monitored by STL; when the ``avoid`` clause's margin
  falls below the switch threshold MPC takes over (the clause enforced, the pre-grasp region as
  its goal) and hands back at the pre-grasp pose (:mod:`stepstl.runtime.switching`);
- ``policy``: the policy alone (no monitor, no MPC), as trained, on the same layout;
- ``mpc``: STL-guided MPC runs the whole pick (the plan's executor set to ``mpc``), its safety
  clauses planned with :func:`~stepstl.runtime.switching.emphasized` robustness as in the
  switching arm's recovery (unscaled, the far goal masks the keep-out and the plan crosses it).

Counts come from the simulator, not from the monitor: *collided* - a MuJoCo contact between any
robot geom and the obstacle at any step; *detected* - the first switch came before the first
contact (switching arm); *rerouted* - switched and never touched the obstacle; *completed* -
the cube lifted out of the chest: after the episode the arm lifts :data:`LIFT_M` with the
gripper as it was, and the cube must then be held with its bottom above the chest's walls
(:class:`stepstl.sim.policy_eval.PickJudge`); the policy-only arm lifts by itself.

Written into ``DIR``: ``results.jsonl`` (one line per trial), ``trials/<arm>-<seed>/history.jsonl``
(loop arms), ``rq2.json`` and ``rq2.md`` (the table), ``rq2.png`` (top-down and side view of one
switching trial in the seed's colours: yellow the policy's path, red the policy's own
continuation from the intervention point - the policy-only arm on the same layout -, blue the
intervention point, green the MPC recovery).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from stepstl.errors import EvalError

ARMS = ("switching", "policy", "mpc")
INSTRUCTION = "pick up the yellow cube within 8 seconds while avoiding the obstacle"
SCENARIO = "chest_obstacle"
LIFT_M = 0.12       #: the lift after a loop episode, m
LIFT_SPEED = 0.12   #: m/s
TIME_BUDGET_S = 8.5  #: sim seconds a loop episode may run (the instruction's 8 s window + 0.5)
POLICY_STEPS = 425   #: steps the policy-only arm may run (the same 8.5 s)


@dataclass(frozen=True)
class Rq2Trial:
    """One trial of one arm; a line of ``results.jsonl``."""

    arm: str
    seed: int
    completed: bool
    collided: bool
    contact_steps: int
    first_contact: int | None
    switches: tuple[dict[str, Any], ...]
    detected: bool | None
    rerouted: bool | None
    episode_status: str
    cause: str
    steps: int
    wall_time: float
    path: tuple[tuple[float, float, float], ...] = field(default=(), repr=False)
    executor_at: tuple[str, ...] = field(default=(), repr=False)

    def to_dict(self, with_path: bool = True) -> dict[str, Any]:
        d = asdict(self)
        d["switches"] = list(self.switches)
        if with_path:
            d["path"] = [list(p) for p in self.path]
            d["executor_at"] = list(self.executor_at)
        else:
            d.pop("path")
            d.pop("executor_at")
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Rq2Trial:
        d = dict(d)
        d["switches"] = tuple(d.get("switches", ()))
        d["path"] = tuple(tuple(p) for p in d.get("path", ()))
        d["executor_at"] = tuple(d.get("executor_at", ()))
        return cls(**d)


class _Watched:
    """Env proxy for the loop: after every step, the ground-truth contact count and the path."""

    def __init__(self, env: Any, judge: Any) -> None:
        self.env, self.judge = env, judge
        self.path: list[tuple[float, float, float]] = []
        self.k = 0

    def reset(self, *, seed=None, options=None):
        return self.env.reset(seed=seed, options=options)

    def step(self, action):
        out = self.env.step(action)
        self.judge.update(self.k)
        self.path.append(tuple(float(v) for v in self.env.tcp_pose()[0]))
        self.k += 1
        return out

    def observe(self):
        return self.env.observe()

    def robot_state(self):
        return self.env.robot_state()


def _plan(env: Any):
    from stepstl.compiler import compile_plan
    from stepstl.planner import PlanRequest, make_planner
    from stepstl.spec import format_issues, validate

    scene = env.observe()
    request = PlanRequest(INSTRUCTION, scene)
    spec = make_planner("rules").plan(request)
    issues = validate(spec, request.catalog, scene)
    if issues:
        raise EvalError(f"the RQ2 instruction does not validate: {format_issues(issues)}")
    return compile_plan(spec, request.catalog, scene)


def run_rq2_trial(arm: str, seed: int, policy: Any, env: Any, out: Path | None,
                  threshold: float = 0.025) -> Rq2Trial:
    """One trial; ``env`` is a velocity-controlled ``chest_obstacle`` environment (reused)."""
    import dataclasses

    from stepstl.runtime import MpcExecutor, RunConfig, run
    from stepstl.runtime.switching import (
        EmphasizedMpc,
        RecoveryMpc,
        SwitchConfig,
        plan_switching,
    )
    from stepstl.sim.policy_eval import PickJudge, SimSensors, run_policy

    if arm not in ARMS:
        raise EvalError(f"unknown RQ2 arm {arm!r}; expected one of {', '.join(ARMS)}")
    t0 = time.perf_counter()
    env.reset(seed=seed)
    cube = next(o.name for o in env.scenario.objects if o.kind == "cube")
    judge = PickJudge(env, cube)
    if arm == "policy":
        r = run_policy(env, policy, judge, POLICY_STEPS)
        return Rq2Trial(arm, seed, r.success, judge.first_contact is not None,
                        judge.contact_steps, judge.first_contact, (), None, None,
                        "policy_only", r.detail, r.steps, round(time.perf_counter() - t0, 2),
                        r.path, ("policy",) * len(r.path))
    plan = _plan(env)
    watched = _Watched(env, judge)
    mpc = MpcExecutor(dt=plan.dt)
    if arm == "mpc":
        plan = dataclasses.replace(plan, subtasks=tuple(
            dataclasses.replace(s, executor="mpc") for s in plan.subtasks))
        executors: dict[str, Any] = {"mpc": EmphasizedMpc(mpc)}
        switches = None
    else:
        from stepstl.policy.executor import PolicyExecutor

        plan, switches = plan_switching(plan, SwitchConfig(threshold=threshold))
        executors = {"policy": PolicyExecutor(policy, SimSensors(env)), "mpc": RecoveryMpc(mpc)}
    folder = None if out is None else out / "trials" / f"{arm}-{seed}"
    if folder is not None:
        folder.mkdir(parents=True, exist_ok=True)
    config = RunConfig(history_path=None if folder is None else folder / "history.jsonl",
                       overwrite=True, max_recalls=0, max_steps=int(TIME_BUDGET_S / plan.dt))
    episode = run(plan, watched, executors, config=config, reset=False, switches=switches,
                  substitute=None, stop=lambda: env.time > TIME_BUDGET_S)
    steps = watched.k
    grip = 0.0 if env.gripper_width() < 0.5 * 0.084 else 0.084
    lift = np.array([0.0, 0.0, LIFT_SPEED, 0.0, grip])
    for _ in range(round(LIFT_M / LIFT_SPEED / env.config.dt)):
        watched.step(lift)
    completed = judge.lifted_out()
    events = [e for e in episode.events if e.kind.value == "switch"]
    sw = tuple({"step": e.step, **{k: v for k, v in e.data.items()}} for e in events)
    executor_at = _timeline(episode, steps + (watched.k - steps))
    detected = rerouted = None
    if arm == "switching":
        first = next((s["step"] for s in sw if s.get("why") == "trigger"), None)
        detected = first is not None and (judge.first_contact is None
                                          or first < judge.first_contact)
        rerouted = first is not None and judge.first_contact is None
    cause = "" if episode.feedback is None else episode.feedback.text()
    return Rq2Trial(arm, seed, completed, judge.first_contact is not None, judge.contact_steps,
                    judge.first_contact, sw, detected, rerouted, episode.status.value,
                    cause[:400], steps, round(time.perf_counter() - t0, 2),
                    tuple(watched.path), executor_at)


def _timeline(episode: Any, n: int) -> tuple[str, ...]:
    """The executor that acted at each step, from the start and switch events."""
    current = "mpc"
    changes: list[tuple[int, str]] = []
    for e in episode.events:
        if e.kind.value == "start":
            changes.append((e.step, e.data.get("executor", current)))
        elif e.kind.value == "switch":
            changes.append((e.step, e.data.get("to", current)))
    out = []
    j = 0
    for k in range(n):
        while j < len(changes) and changes[j][0] <= k:
            current = changes[j][1]
            j += 1
        out.append(current)
    return tuple(out)


def run_rq2(policy_path: str | Path, out: str | Path, *, trials: int = 30, seed: int = 0,
            arms: tuple[str, ...] = ARMS, threshold: float = 0.025, threads: int = 1,
            progress: Callable[[Rq2Trial], None] | None = None) -> list[Rq2Trial]:
    """Every arm on seeds ``seed .. seed + trials - 1``; resumable: trials already in
    ``OUT/results.jsonl`` are kept and skipped."""
    from stepstl.policy.train import load_policy, set_threads
    from stepstl.sim import make_env

    bad = [a for a in arms if a not in ARMS]
    if bad or trials < 1:
        raise EvalError(f"RQ2 needs trials >= 1 and arms among {', '.join(ARMS)}; got "
                        f"trials={trials}, arms={list(arms)}")
    set_threads(threads)
    policy = load_policy(policy_path)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    results_path = out / "results.jsonl"
    done: dict[tuple[str, int], Rq2Trial] = {}
    if results_path.is_file():
        for line in results_path.read_text(encoding="utf-8").splitlines():
            if line.strip():
                t = Rq2Trial.from_dict(json.loads(line))
                done[(t.arm, t.seed)] = t
    env = make_env(SCENARIO, control="velocity")
    results = []
    try:
        with results_path.open("a", encoding="utf-8") as f:
            for s in range(seed, seed + trials):
                for arm in arms:
                    if (arm, s) in done:
                        results.append(done[(arm, s)])
                        continue
                    r = run_rq2_trial(arm, s, policy, env, out, threshold)
                    f.write(json.dumps(r.to_dict()) + "\n")
                    f.flush()
                    results.append(r)
                    if progress is not None:
                        progress(r)
    finally:
        env.close()
    return results


def summary(results: list[Rq2Trial]) -> dict[str, dict[str, Any]]:
    """Per arm: n, completed, collided, detected, rerouted (None where it does not apply)."""
    out: dict[str, dict[str, Any]] = {}
    for arm in ARMS:
        rs = [r for r in results if r.arm == arm]
        if not rs:
            continue
        sw = arm == "switching"
        out[arm] = {"n": len(rs), "completed": sum(r.completed for r in rs),
                    "collided": sum(r.collided for r in rs),
                    "detected": sum(bool(r.detected) for r in rs) if sw else None,
                    "rerouted": sum(bool(r.rerouted) for r in rs) if sw else None,
                    "switched": sum(bool(r.switches) for r in rs) if sw else None,
                    "median_wall_s": float(np.median([r.wall_time for r in rs]))}
    return out


SEED_PAPER = {"switching": {"detected": 29, "rerouted": 25, "completed": 22},
              "policy": {"collided": 28}, "mpc": {"completed": 6}}


def markdown(results: list[Rq2Trial]) -> str:
    """The RQ2 table (ground-truth counts), with the seed paper's numbers beside it."""
    from stepstl.eval.report import wilson

    rows = [("| arm | n | threat detected before contact | rerouted without contact | "
             "grasp completed (Wilson 95 %) | collided with the obstacle |"),
            "|---|---|---|---|---|---|"]

    def cell(v: int | None, n: int) -> str:
        return "-" if v is None else f"{v}/{n}"

    for arm, s in summary(results).items():
        lo, hi = wilson(s["completed"], s["n"])
        rows.append(f"| {arm} | {s['n']} | {cell(s['detected'], s['n'])} | "
                    f"{cell(s['rerouted'], s['n'])} | "
                    f"{s['completed']}/{s['n']} ({lo:.0%}-{hi:.0%}) | {s['collided']}/{s['n']} |")
    rows.append("")
    rows.append("Seed paper (real robot, N = 30): switching detected 29, rerouted 25, grasp "
                "completed 22; policy alone collided 28; MPC alone avoided but failed the "
                "grasp 24 (completed 6).")
    return "\n".join(rows) + "\n"


def write_outputs(results: list[Rq2Trial], out: str | Path) -> dict[str, Path]:
    """``rq2.json``, ``rq2.md`` and ``rq2.png`` in ``out``."""
    out = Path(out)
    paths = {"json": out / "rq2.json", "md": out / "rq2.md"}
    data = {"instruction": INSTRUCTION, "scenario": SCENARIO, "summary": summary(results),
            "seed_paper": SEED_PAPER,
            "trials": [r.to_dict(with_path=False) for r in results]}
    paths["json"].write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
    paths["md"].write_text(markdown(results), encoding="utf-8")
    fig = figure(results, out / "rq2.png")
    if fig is not None:
        paths["png"] = fig
    return paths


def figure(results: list[Rq2Trial], path: str | Path) -> Path | None:
    """Top-down and side view of a switching trial that switched (one handed back if any;
    None if none switched)."""
    from stepstl.errors import require_package

    switched = [r for r in results if r.arm == "switching" and r.switches and r.path]
    # a trial that was handed back shows the whole mechanism; else the first that switched
    trial = next((r for r in switched if any(s.get("why") == "hand_back" for s in r.switches)),
                 switched[0] if switched else None)
    if trial is None:
        return None
    mpl = require_package("matplotlib", extra="sim", purpose="the RQ2 figure")
    mpl.use("Agg")
    plt = require_package("matplotlib.pyplot", extra="sim", purpose="the RQ2 figure")
    from stepstl.sim.scenario import load_scenario

    poses = load_scenario(SCENARIO).sample(trial.seed)
    alone = next((r for r in results if r.arm == "policy" and r.seed == trial.seed), None)
    p = np.asarray(trial.path[:trial.steps])  # the episode, without the judge's lift after it
    ex = np.asarray(trial.executor_at[:len(p)])
    k0 = next(s["step"] for s in trial.switches if s.get("why") == "trigger")
    fig, (top, side) = plt.subplots(1, 2, figsize=(10, 4.6))
    for ax, (i, j), lab in ((top, (0, 1), ("x (m)", "y (m)")), (side, (1, 2), ("y (m)", "z (m)"))):
        pol = np.where(ex == "policy", 1.0, np.nan)
        ax.plot(p[:, i] * pol, p[:, j] * pol, color="gold", lw=2.5, label="policy")
        mp = np.where(ex != "policy", 1.0, np.nan)
        ax.plot(p[:, i] * mp, p[:, j] * mp, color="tab:green", lw=2.5, label="MPC recovery")
        if alone is not None and len(alone.path) > k0:
            q = np.asarray(alone.path)[k0:]
            ax.plot(q[:, i], q[:, j], color="tab:red", lw=1.5, ls="--",
                    label="policy's own continuation")
        ax.scatter([p[k0, i]], [p[k0, j]], color="tab:blue", s=70, zorder=5,
                   label="intervention")
        ax.set_xlabel(lab[0])
        ax.set_ylabel(lab[1])
        ax.grid(alpha=0.3)
    (ox, oy, oz), _ = poses["obstacle"]
    (cx, cy, cz), _ = poses["yellow_cube"]
    top.add_patch(plt.Rectangle((ox - 0.015, oy - 0.015), 0.03, 0.03, color="grey"))
    top.add_patch(plt.Circle((ox, oy), 0.083, fill=False, ls=":", color="grey"))
    top.scatter([cx], [cy], marker="s", color="yellow", edgecolor="k", s=60, label="cube")
    side.add_patch(plt.Rectangle((oy - 0.015, 0.0), 0.03, 2 * oz, color="grey"))
    side.scatter([cy], [cz], marker="s", color="yellow", edgecolor="k", s=60)
    top.set_aspect("equal")
    top.set_title(f"top-down, seed {trial.seed}")
    side.set_title("side (y-z)")
    top.legend(fontsize=7, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


def cli_main(args: Any) -> int:
    """``stepstl eval rq2``: run, print the table, write the outputs."""
    import sys

    from stepstl.errors import require_package

    if not args.policy:
        raise EvalError("stepstl eval rq2 needs --policy CHECKPOINT (train one with: stepstl "
                        "policy train DEMOS --out policy.pt)")
    arms = tuple(a.strip() for a in args.arms.split(",") if a.strip()) \
        if args.arms != "stl" else ARMS
    tqdm = require_package("tqdm", extra="sim", purpose="the progress bar")
    bar = tqdm.tqdm(total=args.trials * len(arms), desc="rq2", unit="trial", file=sys.stderr,
                    disable=args.quiet or not sys.stderr.isatty())

    def progress(r: Rq2Trial) -> None:
        bar.set_postfix_str(f"{r.arm} seed {r.seed}: "
                            f"{'completed' if r.completed else 'not completed'}"
                            f"{', collided' if r.collided else ''}", refresh=False)
        bar.update(1)

    try:
        results = run_rq2(args.policy, args.out, trials=args.trials, seed=args.seed, arms=arms,
                          threshold=args.switch_threshold, progress=progress)
    finally:
        bar.close()
    paths = write_outputs(results, args.out)
    print(markdown(results))
    for p in paths.values():
        print(f"wrote {p}")
    return 0
