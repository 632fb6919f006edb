"""One trial: (task, arm, seed) -> :class:`TrialResult`.

The trial resets the task's scenario with the trial seed (the seed draws the layout within the
task's pose noise), plans the instruction with the offline formalizer against the true scene,
validates and compiles it, runs it with STL-guided MPC through a :class:`TruthRecorder`, lets
the world settle, and hands the recorded true state to the oracle. The sim-clock
``time_budget`` of the task stops the episode (``stop``). A planning or compile failure is a
recorded failure with its cause, not an exception.

Arms:

- ``stl``: stepstl as shipped: STL monitors; on a violation the planner is recalled with the
  STL feedback (violated clause, margin, step, scene snapshot), up to the task's
  ``max_recalls``.
- ``stl-norecall``: the same first plan, no recall (a violation ends the episode): what the
  feedback loop adds.
- ``cost``: the VLM-MPC-Cost baseline (:mod:`stepstl.runtime.cost`): the same spec from the
  same planner, compiled to weighted cost terms over the same predicates
  (:mod:`stepstl.compiler.cost`), executed by the same MPC executor minimizing that cost, and
  recalled when the failure cost crosses its threshold, with only the scalar cost and the
  scene snapshot as feedback.
- ``cost-norecall``: the baseline's first plan without recall.
"""

from __future__ import annotations

import time as _time
from dataclasses import asdict, dataclass, field
from enum import Enum
from pathlib import Path
from typing import Any

from stepstl.eval.tasks import Task

ARMS = ("stl", "stl-norecall", "cost", "cost-norecall")
SETTLE_S = 1.0  #: seconds the arm holds still, gripper open, after the episode (recorded)


class TrialStatus(str, Enum):
    """How a trial ended (independent of the oracle's verdict)."""

    RAN = "ran"                   #: the episode ran; the oracle judged it
    PLAN_FAILED = "plan_failed"   #: the instruction could not be planned or compiled
    ERROR = "error"               #: the simulator or the loop raised


@dataclass(frozen=True)
class TrialResult:
    """One line of ``results.jsonl``; the key is ``(task, arm, seed)``."""

    task: str
    arm: str
    seed: int
    experiment: str
    group: str
    status: TrialStatus
    safe_success: bool
    done: bool
    safe: bool
    cause: str
    episode_status: str = ""
    recalls: int = 0
    sim_time: float = 0.0
    wall_time: float = 0.0
    checks: tuple[dict[str, Any], ...] = ()
    history: str = ""
    revisions: tuple[str, ...] = field(default_factory=tuple)
    #: sim time of every recall, s
    recall_times: tuple[float, ...] = ()
    #: ground-truth knocks (:func:`stepstl.eval.oracle.knocks`): ``{time, object, distance}``
    knocks: tuple[dict[str, Any], ...] = ()
    #: the trial's run report page (plots, history link), "" when none was written
    report: str = ""

    @property
    def key(self) -> tuple[str, str, int]:
        return (self.task, self.arm, self.seed)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["status"] = self.status.value
        d["checks"] = list(self.checks)
        d["revisions"] = list(self.revisions)
        d["recall_times"] = list(self.recall_times)
        d["knocks"] = list(self.knocks)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TrialResult:
        d = dict(d)
        d["status"] = TrialStatus(d["status"])
        d["checks"] = tuple(d.get("checks", ()))
        d["revisions"] = tuple(d.get("revisions", ()))
        d["recall_times"] = tuple(d.get("recall_times", ()))
        d["knocks"] = tuple(d.get("knocks", ()))
        return cls(**d)


_ENVS: dict[str, Any] = {}  # one environment per scenario per worker process


def _env(task: Task) -> Any:
    from stepstl.sim import make_env

    key = f"{task.scenario}|{sorted(task.randomize.items())}"
    if key not in _ENVS:
        _ENVS[key] = make_env(task.scenario_config(), control="velocity")
    return _ENVS[key]


_HOMES: dict[int, Any] = {}  # each environment's own config, before any start-pose draw


def start_config(env: Any, task: Task, seed: int) -> Any:
    """The environment's config with the trial's start pose: its home within the task's
    ``start`` noise (uniform, drawn from the seed, kept inside the workspace)."""
    import dataclasses

    import numpy as np

    base = _HOMES.setdefault(id(env), env.config)
    if not task.start:
        return base
    rng = np.random.default_rng([int(seed), 0x5747])
    home = np.asarray(base.home_pos, float)
    half = np.array([task.start.get(k, 0.0) for k in ("x", "y", "z")])
    drawn = home + rng.uniform(-half, half)
    sc = env.scenario
    drawn = np.clip(drawn, np.asarray(sc.workspace_lo) + 0.01, np.asarray(sc.workspace_hi) - 0.01)
    return dataclasses.replace(base, home_pos=tuple(float(v) for v in drawn))


def run_trial(task: Task, arm: str, seed: int, out: str | Path | None = None) -> TrialResult:
    """Run one trial and judge it; ``out`` is the folder for this trial's history
    (``history.jsonl``, ``replans.json``), None keeps nothing on disk."""
    from stepstl.errors import EvalError

    if arm not in ARMS:
        raise EvalError(f"unknown arm {arm!r}; expected one of {', '.join(ARMS)}")
    t0 = _time.perf_counter()
    base = dict(task=task.id, arm=arm, seed=seed, experiment=task.experiment, group=task.group)
    try:
        return _run(task, arm, seed, out, base, t0)
    except Exception as exc:  # noqa: BLE001 - a crashed trial is a recorded failure
        return TrialResult(**base, status=TrialStatus.ERROR, safe_success=False, done=False,
                           safe=False, cause=f"error: {type(exc).__name__}: {exc}"[:300],
                           wall_time=_time.perf_counter() - t0)


def _run(task: Task, arm: str, seed: int, out: str | Path | None, base: dict[str, Any],
         t0: float) -> TrialResult:
    import json

    import numpy as np

    from stepstl.compiler import check_consistency, compile_plan
    from stepstl.errors import PlannerError, SpecError
    from stepstl.eval.oracle import TruthRecorder, judge
    from stepstl.planner import PlanRequest, make_planner
    from stepstl.runtime import MpcExecutor, Replanner, RunConfig, run
    from stepstl.spec import format_issues, validate

    env = _env(task)
    env.config = start_config(env, task, seed)
    env.reset(seed=seed)
    recorder = TruthRecorder(env)
    recorder.begin()
    scene = env.observe()
    planner = make_planner("rules")
    request = PlanRequest(task.instruction, scene)

    def failed(cause: str) -> TrialResult:
        return TrialResult(**base, status=TrialStatus.PLAN_FAILED, safe_success=False,
                           done=False, safe=False, cause=cause[:300],
                           wall_time=_time.perf_counter() - t0)

    try:
        spec = planner.plan(request)
    except PlannerError as exc:
        return failed(f"planner: {exc}")
    issues = validate(spec, request.catalog, scene)
    if issues:
        return failed(f"spec invalid: {format_issues(issues)}")
    try:
        plan = compile_plan(spec, request.catalog, scene)
    except SpecError as exc:
        return failed(f"compile: {exc}")
    issues = check_consistency(plan, scene)
    if issues:
        return failed(f"plan inconsistent: {format_issues(issues)}")
    folder = None if out is None else Path(out)
    if folder is not None:
        folder.mkdir(parents=True, exist_ok=True)
    recalls = 0 if arm.endswith("-norecall") else task.max_recalls
    history = None if folder is None else folder / "history.jsonl"
    budget = task.time_budget
    if arm.startswith("cost"):
        from stepstl.runtime import default_supervisors
        from stepstl.runtime.cost import CostMpcExecutor, CostReplanner, CostSupervisor

        from stepstl.compiler.cost import CostWeights

        config = RunConfig(history_path=history, overwrite=True, max_recalls=recalls,
                           clause_recall=False, completion="reached")
        # the task's tolerated violation (m) priced like a safety term's
        weights = CostWeights(threshold=CostWeights.safety * max(-task.recall_threshold, 0.0))
        supervisor = CostSupervisor(default_supervisors(config), weights)
        replanner = (CostReplanner(planner, request, spec, supervisor=supervisor)
                     if recalls else None)
        episode = run(plan, recorder, {"mpc": CostMpcExecutor(dt=plan.dt, weights=weights)},
                      config=config,
                      seed=seed, reset=False, recall=replanner, supervisors=[supervisor],
                      stop=lambda: env.time > budget)
    else:
        config = RunConfig(history_path=history, overwrite=True, max_recalls=recalls,
                           recall_threshold=task.recall_threshold)
        replanner = Replanner(planner, request, spec) if recalls else None
        episode = run(plan, recorder, {"mpc": MpcExecutor(dt=plan.dt)}, config=config,
                      seed=seed, reset=False, recall=replanner, stop=lambda: env.time > budget)
    hold = np.array([0.0, 0.0, 0.0, 0.0, 0.084])
    for _ in range(round(SETTLE_S / env.config.dt)):
        recorder.step(hold)
    truth = recorder.trace()
    verdict = judge(task, truth)
    from stepstl.eval.oracle import knocks

    recall_times = tuple(round(e.step * plan.dt, 3) for e in episode.events
                         if e.kind.value == "recall")
    attempts = [] if replanner is None else [a.to_dict() for a in replanner.attempts]
    revisions = tuple(
        f"attempt {a['attempt']}: {r['path']}: "
        + ("retry, references re-bound" if r["old"] is None and r["new"] is None
           else f"{r['old']} -> {r['new']}")
        for a in attempts for r in a["revisions"])
    if folder is not None and attempts:
        (folder / "replans.json").write_text(json.dumps(attempts, indent=1) + "\n",
                                             encoding="utf-8")
    page = ""
    if folder is not None and history is not None and history.exists():
        page = _run_report(folder, episode, scene, history)
    cause = verdict.cause()
    if (not verdict.safe_success and episode.feedback is not None
            and episode.status.value != "succeeded"):  # what the system itself saw last
        system = f"system {episode.status.value}: {episode.feedback.text()}"
        cause = f"{cause}; {system}" if cause else system
    if not verdict.safe_success and episode.status.value == "interrupted":
        cause = f"time budget {budget:g} s ran out; {cause}"
    return TrialResult(
        **base, status=TrialStatus.RAN, safe_success=verdict.safe_success, done=verdict.done,
        safe=verdict.safe, cause=cause[:600], episode_status=episode.status.value,
        recalls=len(attempts), sim_time=round(env.time, 3),
        wall_time=round(_time.perf_counter() - t0, 2),
        checks=tuple(c.to_dict() for c in verdict.checks),
        history="" if folder is None else str(folder / "history.jsonl"), revisions=revisions,
        recall_times=recall_times,
        knocks=tuple(k.to_dict() for k in knocks(truth, watch=frozenset(
            c.relative_to for c in task.checks if c.kind == "at" and c.relative_to))),
        report=page)


def _run_report(folder: Path, episode: Any, scene: Any, history: Path) -> str:
    """The trial's run report (trajectory and robustness plots, index.html); "" if it could
    not be drawn (a report is an aid: its failure does not fail the trial)."""
    import logging

    from stepstl.errors import StepError
    from stepstl.runtime import read_history
    from stepstl.runtime.report import write_report

    try:
        page = write_report(folder / "report", episode.plan, scene, read_history(history),
                            episode, history_path=history, overwrite=True)
    except (StepError, OSError, ValueError) as exc:
        logging.getLogger(__name__).warning("no run report for %s: %s", folder, exc)
        return ""
    return str(page)
