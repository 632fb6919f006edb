"""Trials in a process pool, resumable through a JSON Lines results file.

:func:`run_trials` runs every ``(task, arm, seed)`` of a plan that is not in
``OUT/results.jsonl`` yet, in a :class:`concurrent.futures.ProcessPoolExecutor` (each worker
keeps one simulator environment per scenario; every trial resets it with its own seed, so no
state is shared between trials). Each finished result is appended as one line and flushed
before the next is awaited: an interrupted run loses at most the trials in flight, and a rerun
skips the finished ones. Per-trial histories go to ``OUT/trials/<task>/<arm>-<seed>/``.
"""

from __future__ import annotations

import json
import os
import sys
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from stepstl.errors import EvalError
from stepstl.eval.tasks import Task
from stepstl.eval.trial import ARMS, TrialResult, run_trial

RESULTS = "results.jsonl"


@dataclass(frozen=True)
class TrialKey:
    """One trial to run."""

    task: Task
    arm: str
    seed: int

    @property
    def key(self) -> tuple[str, str, int]:
        return (self.task.id, self.arm, self.seed)


def trial_plan(tasks: Iterable[Task], arms: Iterable[str], trials: int, seed: int = 0
               ) -> list[TrialKey]:
    """Every (task, arm, seed) with seeds ``seed .. seed + trials - 1`` (the same layouts for
    every arm of a task), seed-major: every task's first seed comes before any task's second,
    so a run stopped part-way has about the same N for every task."""
    arms = tuple(arms)
    bad = [a for a in arms if a not in ARMS]
    if bad:
        raise EvalError(f"unknown arm(s) {', '.join(bad)}; expected some of {', '.join(ARMS)}")
    if trials < 1:
        raise EvalError(f"--trials must be >= 1, got {trials}")
    tasks = tuple(tasks)
    return [TrialKey(t, a, seed + i) for i in range(trials) for t in tasks for a in arms]


def read_results(path: str | Path) -> list[TrialResult]:
    """The results recorded so far; a torn last line (a run killed mid-write) is skipped, and a
    key recorded twice keeps its last result."""
    p = Path(path)
    if not p.exists():
        return []
    out: dict[tuple[str, str, int], TrialResult] = {}
    for line in p.read_text(encoding="utf-8").splitlines():
        if not line.strip():
            continue
        try:
            r = TrialResult.from_dict(json.loads(line))
        except (ValueError, TypeError, KeyError):
            continue
        out[r.key] = r
    return list(out.values())


TrialFn = Callable[[Task, str, int, "str | Path | None"], TrialResult]


def _trial_dir(out: Path, k: TrialKey) -> Path:
    return out / "trials" / k.task.id / f"{k.arm}-{k.seed}"


def run_trials(plan: list[TrialKey], out: str | Path, *, workers: int = 1,
               progress: bool = True, trial: TrialFn = run_trial,
               ray: str | None = None) -> list[TrialResult]:
    """Run the trials of ``plan`` not yet in ``OUT/results.jsonl``; return every result of the
    plan (old and new). ``workers == 1`` runs in this process (no pool); ``trial`` is the trial
    function (a picklable top-level function when ``workers > 1``).

    ``ray``: run each trial as a Ray task instead (the ``ray`` extra): ``"auto"`` joins the
    cluster of ``RAY_ADDRESS`` or starts a local one, ``"local"`` always starts a local one,
    anything else is a cluster address (``ray://host:10001``). Results still come back to this
    process, which appends them as they finish; ``workers`` then bounds the tasks in flight.
    The trial folders must be on storage the Ray workers share with this process."""
    if workers < 1:
        raise EvalError(f"--workers must be >= 1, got {workers}")
    folder = Path(out).resolve()
    if folder.exists() and not folder.is_dir():
        raise EvalError(f"--out {str(folder)!r} is a file; give a folder")
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / RESULTS
    done = {r.key: r for r in read_results(path)}
    todo = [k for k in plan if k.key not in done]
    bar = None
    if progress:
        from stepstl.errors import require_package

        tqdm = require_package("tqdm", extra="sim", purpose="the progress bar")
        bar = tqdm.tqdm(total=len(plan), initial=len(plan) - len(todo), unit="trial",
                        file=sys.stderr, desc="trials")
    new: list[TrialResult] = []
    if path.exists() and path.stat().st_size:
        with open(path, "rb") as f:  # a torn last line: start the next result on a new line
            f.seek(-1, os.SEEK_END)
            torn = f.read(1) != b"\n"
        if torn:
            with open(path, "a", encoding="utf-8") as f:
                f.write("\n")
    with open(path, "a", encoding="utf-8") as f:
        def save(r: TrialResult) -> None:
            f.write(json.dumps(r.to_dict()) + "\n")
            f.flush()
            os.fsync(f.fileno())
            new.append(r)
            if bar is not None:
                bar.set_postfix_str(f"{r.task} {r.arm} seed {r.seed}: "
                                    f"{'ok' if r.safe_success else 'fail'}", refresh=False)
                bar.update(1)

        try:
            if ray is not None and todo:
                _run_on_ray(todo, folder, trial, ray, workers, save)
            elif workers == 1:
                for k in todo:
                    save(trial(k.task, k.arm, k.seed, _trial_dir(folder, k)))
            else:
                with ProcessPoolExecutor(max_workers=workers) as pool:
                    pending: set[Future] = {
                        pool.submit(trial, k.task, k.arm, k.seed, _trial_dir(folder, k))
                        for k in todo}
                    while pending:
                        finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                        for fut in finished:
                            save(fut.result())
        finally:
            if bar is not None:
                bar.close()
    keys = {k.key for k in plan}
    merged = {**{k: r for k, r in done.items() if k in keys}, **{r.key: r for r in new}}
    return [merged[k.key] for k in plan if k.key in merged]


def _run_on_ray(todo: list[TrialKey], folder: Path, trial: TrialFn, address: str,
                workers: int, save: Callable[[TrialResult], None]) -> None:
    """The trials as Ray tasks (one CPU each), at most ``max(workers, cluster CPUs)`` in
    flight; each result is saved as it arrives."""
    from stepstl.errors import require_package

    ray = require_package("ray", extra="ray", purpose="running trials on a Ray cluster")
    started = False
    if not ray.is_initialized():
        if address == "local":
            ray.init(include_dashboard=False, log_to_driver=False)
        else:
            ray.init(address=address, include_dashboard=False, log_to_driver=False)
        started = True
    try:
        remote = ray.remote(num_cpus=1)(trial)
        cpus = int(ray.cluster_resources().get("CPU", 1))
        limit = max(workers, cpus)
        queue = list(todo)
        pending: list[Any] = []
        while queue or pending:
            while queue and len(pending) < limit:
                k = queue.pop(0)
                pending.append(remote.remote(k.task, k.arm, k.seed, _trial_dir(folder, k)))
            ready, pending = ray.wait(pending, num_returns=1)
            for ref in ready:
                save(ray.get(ref))
    finally:
        if started:
            ray.shutdown()
