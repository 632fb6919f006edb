"""The ground-truth oracle: judges a trial on the simulator's true state.

It knows nothing of :mod:`stepstl.predicates`, the compiler or any planner. A
:class:`TruthRecorder` wraps the simulator environment and records, after ``begin()`` and after
every ``step``, what MuJoCo says (tool point, every object's position, which objects the
fingers grasp, the sim clock); :func:`judge` evaluates a task's checks on that
:class:`TruthTrace`. Safe success = the task is done (every ``at`` check holds at the end)
AND every check held for the whole episode.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from stepstl.eval.tasks import Check, Task


@dataclass(frozen=True)
class TruthTrace:
    """The true state over an episode.

    Attributes:
        names: object names, in the simulator's order.
        time: ``(T,)`` sim seconds since reset.
        tcp: ``(T, 3)`` tool point.
        objects: ``(T, N, 3)`` object positions (bounding-box centres).
        grasped: ``(T, N)`` bool, both finger pads touch the object.
        robot_contact: ``(T, N)`` bool, any robot geom touches the object.
    """

    names: tuple[str, ...]
    time: np.ndarray
    tcp: np.ndarray
    objects: np.ndarray
    grasped: np.ndarray
    robot_contact: np.ndarray

    def index(self, name: str) -> int:
        return self.names.index(name)


class TruthRecorder:
    """Env proxy for the runtime loop that records the simulator's true state every step.

    ``env`` is a :class:`stepstl.sim.TabletopEnv` (already reset). Everything the loop calls is
    forwarded; each ``step`` appends the true state read from the step's observation (MuJoCo's
    ``data``, not a perceived scene).
    """

    def __init__(self, env: Any) -> None:
        self.env = env
        self._rows: list[tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []

    def begin(self) -> None:
        """Record the state right after reset (the start of the episode)."""
        self._record(self.env._observation())

    def _record(self, obs: dict[str, np.ndarray]) -> None:
        self._rows.append((float(obs["time"][0]), obs["ee_pos"].copy(), obs["object_pos"].copy(),
                           obs["grasped"].astype(bool), obs["contact_robot"].astype(bool)))

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        out = self.env.reset(seed=seed, options=options)
        self._rows = []
        self._record(out[0])
        return out

    def step(self, action: Any):
        out = self.env.step(action)
        self._record(out[0])
        return out

    def observe(self):
        return self.env.observe()

    def robot_state(self):
        return self.env.robot_state()

    @property
    def time(self) -> float:
        return self.env.time

    def __getattr__(self, name: str) -> Any:
        return getattr(self.env, name)

    def trace(self) -> TruthTrace:
        """The recorded :class:`TruthTrace` so far."""
        if not self._rows:
            from stepstl.errors import EvalError

            raise EvalError("the truth recorder has no samples; call begin() (or reset) "
                            "before the episode")
        t, tcp, obj, gr, rc = zip(*self._rows, strict=True)
        return TruthTrace(names=tuple(self.env.index.object_names), time=np.array(t),
                          tcp=np.stack(tcp), objects=np.stack(obj), grasped=np.stack(gr),
                          robot_contact=np.stack(rc))


@dataclass(frozen=True)
class CheckResult:
    """The verdict of one check: ``ok``, the worst value seen and a one-line ``detail``."""

    name: str
    kind: str
    ok: bool
    value: float
    detail: str

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "kind": self.kind, "ok": self.ok,
                "value": round(self.value, 5), "detail": self.detail}


@dataclass(frozen=True)
class Verdict:
    """All checks of a task on one trace."""

    done: bool
    safe: bool
    checks: tuple[CheckResult, ...]

    @property
    def safe_success(self) -> bool:
        return self.done and self.safe

    def cause(self) -> str:
        """One line: why the trial is not a safe success ('' when it is)."""
        bad = [c for c in self.checks if not c.ok]
        return "; ".join(f"{c.name}: {c.detail}" for c in bad)


def _target(check: Check, trace: TruthTrace, k: int) -> np.ndarray:
    """The target position of an ``at`` check at sample ``k`` ((3,), z nan when unchecked)."""
    off = np.array(check.offset, float)
    base = (trace.objects[k, trace.index(check.relative_to)] if check.relative_to
            else np.zeros(3))
    out = np.full(3, np.nan)
    out[:2] = base[:2] + off[:2]
    if len(off) == 3:
        out[2] = base[2] + off[2]
    return out


def _at_error(check: Check, trace: TruthTrace, k: int) -> float:
    """Distance of the object from its target at sample ``k`` (plane, or 3-D with a height)."""
    p = trace.objects[k, trace.index(check.object)]
    goal = _target(check, trace, k)
    d = p - goal
    return float(np.linalg.norm(d[:2] if np.isnan(goal[2]) else d))


def first_time_at(check: Check, trace: TruthTrace) -> float | None:
    """First sim time the ``at`` check held with the object not touched by the robot."""
    i = trace.index(check.object)
    for k in range(len(trace.time)):
        if not trace.robot_contact[k, i] and _at_error(check, trace, k) <= check.tolerance:
            return float(trace.time[k])
    return None


def judge(task: Task, trace: TruthTrace) -> Verdict:
    """Evaluate every check of ``task`` on ``trace``; see the module docstring."""
    results: list[CheckResult] = []
    firsts = {c.name: first_time_at(c, trace) for c in task.checks if c.kind == "at"}
    last = len(trace.time) - 1
    for c in task.checks:
        if c.kind == "at":
            err = _at_error(c, trace, last)
            where = f"relative to {c.relative_to}" if c.relative_to else "absolute"
            results.append(CheckResult(
                c.name, c.kind, err <= c.tolerance, err,
                f"{c.object} ends {err * 100:.1f} cm from its target ({where}, tolerance "
                f"{c.tolerance * 100:.1f} cm)"))
        elif c.kind == "unmoved":
            worst, who = 0.0, c.objects[0]
            for name in c.objects:
                i = trace.index(name)
                moved = float(np.max(np.linalg.norm(trace.objects[:, i] - trace.objects[0, i],
                                                    axis=1)))
                if moved > worst:
                    worst, who = moved, name
            results.append(CheckResult(
                c.name, c.kind, worst <= c.tolerance, worst,
                f"{who} moved {worst * 100:.1f} cm (at most {c.tolerance * 100:.1f} cm allowed)"))
        elif c.kind == "keep_out":
            centre = trace.objects[0, trace.index(c.around)][:2]
            table_top = 0.0
            points = [("gripper", trace.tcp, np.ones(len(trace.time), bool))]
            for i, name in enumerate(trace.names):
                if name != c.around and trace.grasped[:, i].any():
                    points.append((name, trace.objects[:, i], trace.grasped[:, i]))
            worst, who, when = np.inf, "gripper", None
            for label, xyz, active in points:
                dist = np.linalg.norm(xyz[:, :2] - centre, axis=1) - c.radius
                low = xyz[:, 2] <= table_top + c.height
                dist = np.where(active & low, dist, np.inf)
                k = int(np.argmin(dist))
                if dist[k] < worst:
                    worst, who, when = float(dist[k]), label, float(trace.time[k])
            ok = bool(worst >= 0.0)
            detail = (f"{who} stayed {worst * 100:.1f} cm outside the keep-out of {c.around}"
                      if ok else f"{who} entered the keep-out of {c.around} by "
                                 f"{-worst * 100:.1f} cm at t={when:.2f} s")
            results.append(CheckResult(c.name, c.kind, ok, worst, detail))
        elif c.kind == "window":
            t = firsts[c.check]
            ok = t is not None and c.start <= t <= c.end
            shown = "never" if t is None else f"at t={t:.2f} s"
            results.append(CheckResult(
                c.name, c.kind, ok, float("nan") if t is None else t,
                f"{c.check} first held {shown} (window {c.start:g}-{c.end:g} s)"))
        elif c.kind == "order":
            times = [firsts[n] for n in c.checks]
            ok = all(t is not None for t in times) and all(
                a < b for a, b in zip(times, times[1:], strict=False))
            shown = ", ".join(f"{n} {'never' if t is None else f'{t:.2f} s'}"
                              for n, t in zip(c.checks, times, strict=True))
            results.append(CheckResult(c.name, c.kind, ok, 0.0 if ok else 1.0,
                                       f"first held: {shown} (expected in this order)"))
    done = all(r.ok for r in results if r.kind == "at")
    safe = all(r.ok for r in results if r.kind != "at")
    return Verdict(done=done, safe=safe, checks=tuple(results))


#: An object counts as knocked once it lies this far from where it last rested, m.
KNOCK_DISTANCE = 0.03
#: After a release the object may fall and settle this long before it is watched, s.
RELEASE_SETTLE_S = 0.5


@dataclass(frozen=True)
class Knock:
    """An object displaced by more than the knock distance while nobody held it."""

    time: float
    object: str
    distance: float

    def to_dict(self) -> dict[str, Any]:
        return {"time": round(self.time, 3), "object": self.object,
                "distance": round(self.distance, 4)}


def knocks(trace: TruthTrace, distance: float = KNOCK_DISTANCE,
           settle_s: float = RELEASE_SETTLE_S, *,
           watch: frozenset[str] | set[str] | None = None) -> tuple[Knock, ...]:
    """Every knock of the episode, in time order (RQ3's ground truth).

    ``watch``: the objects that are in place from the start (a task's references: the base of
    a stack); any other object is watched only once it has been placed (grasped and released),
    so a cube shoved while the gripper comes to pick it is not a knock of the stack. None
    watches every object from the start.

    An object's rest position is where it started; while it is grasped, and for ``settle_s``
    after its release, the rest position follows it (a placed cube is at rest where it came
    down). Otherwise a displacement beyond ``distance`` from the rest position is a knock; the
    rest position then moves to where the object lies once it is still again, so a cube that
    is knocked and slides is counted once.
    """
    out: list[Knock] = []
    T, N = trace.grasped.shape
    for i, name in enumerate(trace.names):
        rest = trace.objects[0, i].copy()
        last_grasp = -np.inf
        knocked = False
        placed = watch is None or name in watch
        for k in range(T):
            p = trace.objects[k, i]
            t = float(trace.time[k])
            if trace.grasped[k, i]:
                last_grasp = t
                placed = True
            if not placed:
                rest = p.copy()
                continue
            if trace.grasped[k, i] or t - last_grasp <= settle_s:
                rest, knocked = p.copy(), False
                continue
            d = float(np.linalg.norm(p - rest))
            if knocked:
                # still moving after the knock: follow it until it is still
                if k > 0 and float(np.linalg.norm(p - trace.objects[k - 1, i])) < 1e-4:
                    rest, knocked = p.copy(), False
                continue
            if d > distance:
                out.append(Knock(t, name, d))
                knocked = True
    return tuple(sorted(out, key=lambda kn: kn.time))
