"""Whole-task monitors: what must stay true for the rest of the task, whatever subtask is active.

The loop consults every :class:`Supervisor` once a step, next to the active subtask's clause
monitors. Two ship with the package (issue 12):

* :class:`KeptGoals` -- a finished goal stays true (labels ``"kept.<subtask>.<clause>.goal"``,
  after the n-th replan ``"kept.p<n>.<subtask>.<clause>.goal"``). When a subtask completes, the
  state part of each goal clause that is about scene objects (``at_offset``, ``on_top_of``, ``in_region``,
  ``released``, ``holding``, ...; the end effector's own goals are not kept: every later subtask
  moves it) becomes an invariant ``G(body)`` of the rest of the task. A later subtask that
  deliberately moves one of its objects (its ``object`` parameter, or ``motion.moves``) lifts it.
  It is judged on objects at rest (an object still falling or sliding after a release is
  checked once it has come to rest), so a transient bounce that ends on target is not a
  violation, and a knocked-over tower is one as soon as the cubes lie still.
* :class:`Undisturbed` -- every object not being manipulated (not yet, or no longer) keeps its
  place: when the gripper or the carried object came near it, a displacement of its smoothed
  position beyond ``RunConfig.disturb_threshold`` is a violation. An object displaced with the
  robot nowhere near (a person moved it, the scenario slid it) is re-anchored where it comes to
  rest instead: the loop's references re-bind to live poses, and the goal may follow such a move,
  but not one the robot made (a shoved reference object is this violation first).

Positions and speeds come from :class:`ObjectMotion`, which smooths the observed poses over a
short window so that perception noise of a few millimetres neither looks like a displacement nor
keeps an object from ever being at rest.
"""

from __future__ import annotations

import itertools
import math
from collections import deque
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from stepstl.compiler.plan import Clause, Plan, PlanSubtask
from stepstl.predicates.library import END_EFFECTOR, evaluate_channels
from stepstl.stl.ast import Always, Eventually, Formula, Predicate, Until
from stepstl.stl.robustness import robustness
from stepstl.world.scene import Scene
from stepstl.world.state import RobotState

#: The robot counts as having come near an object within this distance of its footprint and
#: above its top (m); a displacement is blamed on the robot only after such an approach.
CONTACT_MARGIN = 0.03


@dataclass(frozen=True)
class Observation:
    """What a supervisor sees at one step.

    Attributes:
        step: task step; ``local_step`` counts from the active subtask's start.
        local_step: see ``step``.
        subtask: the active subtask (the last one during the settle phase).
        scene: the live (observed) scene.
        state: the robot state.
        motion: smoothed object positions and speeds up to this step.
        settling: the plan is finished and the loop waits for the world to come to rest.
    """

    step: int
    local_step: int
    subtask: PlanSubtask
    scene: Scene
    state: RobotState
    motion: ObjectMotion
    settling: bool = False


@dataclass(frozen=True)
class Check:
    """One whole-task invariant's margin at one step.

    Attributes:
        label: its name in history records (``"kept.<subtask>.goal"``, ``"undisturbed.<obj>"``).
        margin: robustness of the invariant at this step (m; negative = broken).
        clause: the clause it stands for (what the recall feedback names), or None for a
            monitor without one (a cost budget, say).
    """

    label: str
    margin: float
    clause: Clause | None


@runtime_checkable
class Supervisor(Protocol):
    """A monitor of the whole task that the loop consults every step.

    ``start`` is called when a subtask becomes active (after a replan: with the new plan's
    first subtask and ``replanned=True``), ``complete`` when one completes, and ``check`` at
    every step, including the settle phase; the loop recalls with the least robust check
    below ``RunConfig.recall_threshold`` and records every check in the history.
    """

    def start(self, plan: Plan, subtask: PlanSubtask, obs: Observation, *,
              replanned: bool = False) -> None: ...

    def complete(self, subtask: PlanSubtask, obs: Observation) -> None: ...

    def check(self, obs: Observation) -> Sequence[Check]: ...


class ObjectMotion:
    """Smoothed positions and speeds of every entity over the last ``window`` observations.

    Args:
        window: observations kept (>= 2). The position is their mean over the newer half; the
            speed is the norm of the least-squares slope of position over time, so noise of
            standard deviation sigma per axis reads as about
            ``sigma * sqrt(12 dt) / (window dt) ** 1.5`` m/s per axis (3 mm over 0.5 s at
            dt = 0.02 s: 4 mm/s).
        dt: seconds per observation.
    """

    def __init__(self, window: int, dt: float) -> None:
        self.window = max(2, int(window))
        self.dt = float(dt)
        self._p: dict[str, deque[np.ndarray]] = {}
        self._held: str | None = None
        self._speed: dict[str, float] = {}  # this observation's speeds, computed once

    def update(self, scene: Scene, held: str | None = None) -> None:
        """Take one observation; ``held`` is the object in the gripper. An object just let go
        starts a fresh window: it is at rest only once a whole window after the release is."""
        if self._held is not None and self._held != held:
            self._p.pop(self._held, None)
        self._held = held
        self._speed = {}
        for e in scene.entities:
            buf = self._p.setdefault(e.name, deque(maxlen=self.window))
            buf.append(np.asarray(e.pose.position, float))

    def position(self, name: str) -> np.ndarray:
        """Mean position over the newer half of the window, ``(3,)``."""
        buf = self._p[name]
        half = len(buf) // 2
        return sum(itertools.islice(buf, half, None)) / (len(buf) - half)

    def speed(self, name: str) -> float:
        """Estimated speed, m/s (infinite until two observations exist)."""
        if name in self._speed:
            return self._speed[name]
        buf = self._p.get(name, ())
        if len(buf) < 2:
            return math.inf
        p = np.asarray(buf)
        t = np.arange(len(p), dtype=float) * self.dt
        t -= t.mean()
        slope = (t @ (p - p.mean(axis=0))) / float(t @ t)
        self._speed[name] = v = float(np.linalg.norm(slope))
        return v

    def at_rest(self, name: str, speed: float) -> bool:
        """A whole window observed (since the start, or since it was let go) and its speed
        below ``speed``: a carried object's last descent is not averaged with its lift."""
        return len(self._p.get(name, ())) == self.window and self.speed(name) < speed

    def names(self) -> tuple[str, ...]:
        return tuple(self._p)


def manipulated(subtask: PlanSubtask) -> frozenset[str]:
    """Objects a subtask deliberately moves: its ``object`` parameter and ``motion.moves``."""
    out = set()
    obj = subtask.params.get("object")
    if isinstance(obj, str):
        out.add(obj)
    if subtask.motion is not None and subtask.motion.moves is not None:
        out.add(subtask.motion.moves)
    return frozenset(out)


def state_part(phi: Formula) -> Formula | None:
    """The non-temporal body of a goal ``F[a,b] (G[0,h] body)``, or None when it has none."""
    while isinstance(phi, (Eventually, Always)):
        phi = phi.arg
    if _temporal(phi):
        return None
    return phi


def _temporal(phi: Formula) -> bool:
    if isinstance(phi, (Eventually, Always, Until)):
        return True
    return any(_temporal(c) for c in phi.children())


@dataclass(frozen=True)
class _Kept:
    label: str
    clause: Clause
    body: Formula
    channels: Mapping[str, object]
    objects: frozenset[str]


class KeptGoals:
    """Finished goals stay true; see the module docstring.

    Args:
        speed: objects are at rest below this speed (m/s); a kept goal is judged only when
            every object it reads is at rest.
    """

    def __init__(self, speed: float) -> None:
        self.speed = float(speed)
        self.kept: dict[str, _Kept] = {}
        self._broken: dict[str, int] = {}  # step of the first broken reading, per label
        self.plans = 0  # replans so far: labels of later plans' goals say which plan they are

    def start(self, plan: Plan, subtask: PlanSubtask, obs: Observation, *,
              replanned: bool = False) -> None:
        if replanned:
            # the new plan answers what broke: keep what still holds, let go of the rest
            self.kept = {k: g for k, g in self.kept.items() if self._margin(g, obs) >= 0}
            self.plans += 1
        moving = manipulated(subtask)
        self.kept = {k: g for k, g in self.kept.items() if not g.objects & moving}

    def complete(self, subtask: PlanSubtask, obs: Observation) -> None:
        for i, clause in enumerate(subtask.clauses):
            if clause.kind != "goal":
                continue
            body = state_part(clause.formula)
            if body is None:
                continue
            names = body.signals()
            channels = {n: subtask.channels[n] for n in names}
            if any(_subject(inst) == END_EFFECTOR or not inst.entities()
                   for inst in channels.values()):
                continue  # the end effector's own goals: every later subtask moves it
            objects = frozenset(e for inst in channels.values() for e in inst.entities())
            plan = f"p{self.plans}." if self.plans else ""
            label = f"kept.{plan}{subtask.index}.{i}.goal"
            words = f"{clause.words or subtask.description} (kept after it completed)"
            kept = Clause(kind="goal", formula=Always(body), anchor=clause.anchor,
                          source=clause.source, words=words, scope="task",
                          reading=clause.reading)
            self.kept[label] = _Kept(label, kept, body, channels, objects)

    def check(self, obs: Observation) -> list[Check]:
        out = []
        for g in self.kept.values():
            if not all(obs.motion.at_rest(o, self.speed) for o in g.objects if o in obs.scene):
                continue  # judged once its objects lie still
            margin = self._margin(g, obs)
            if margin < 0:
                # broken for a whole motion window since the first broken reading: the window's
                # speed fit lags a slide that has just begun, so that reading can be mid-slide
                first = self._broken.setdefault(g.label, obs.step)
                if obs.step - first < obs.motion.window - 1:
                    continue
            else:
                self._broken.pop(g.label, None)
            out.append(Check(g.label, margin, g.clause))
        return out

    @staticmethod
    def _margin(g: _Kept, obs: Observation) -> float:
        z = evaluate_channels(g.channels, obs.state, obs.scene)
        trace = {k: np.asarray([float(v)]) for k, v in z.items()}
        return float(robustness(g.body, trace))


def _subject(inst: object) -> object:
    return dict(getattr(inst, "params", ())).get("subject")


@dataclass
class _Anchor:
    position: np.ndarray | None = None  # None: re-anchored once the object is at rest
    touched: bool = False


class Undisturbed:
    """Objects that are not being manipulated stay where they are; see the module docstring.

    Args:
        threshold: displacement that counts as disturbing, m.
        speed: an object is at rest below this speed (m/s); where it rests is its anchor.
    """

    def __init__(self, threshold: float, speed: float) -> None:
        self.threshold = float(threshold)
        self.speed = float(speed)
        self.anchors: dict[str, _Anchor] = {}
        self.active: frozenset[str] = frozenset()
        self.moved_by_others: list[tuple[int, str]] = []
        self._clauses: dict[str, Clause] = {}

    def start(self, plan: Plan, subtask: PlanSubtask, obs: Observation, *,
              replanned: bool = False) -> None:
        if replanned:  # the new plan starts from the world as it is now
            self.anchors = {}
        for name in self.active - manipulated(subtask):
            self.anchors[name] = _Anchor()  # no longer manipulated: anchored where it rests
        self.active = manipulated(subtask)

    def complete(self, subtask: PlanSubtask, obs: Observation) -> None:
        pass  # released objects are re-anchored when the next subtask (or the settle) starts

    def check(self, obs: Observation) -> list[Check]:
        if obs.settling and self.active:
            # the plan is done: what it moved last is anchored where it comes to rest
            for name in self.active:
                self.anchors[name] = _Anchor()
            self.active = frozenset()
        free = set(self.active)
        if obs.state.held is not None:
            free.add(obs.state.held)
        out = []
        for e in obs.scene.entities:
            if e.name in free:
                self.anchors[e.name] = _Anchor()  # anchored again once let go and at rest
                continue
            a = self.anchors.setdefault(e.name, _Anchor())
            if a.position is None:
                if obs.motion.at_rest(e.name, self.speed):
                    a.position, a.touched = obs.motion.position(e.name), False
                continue
            a.touched = a.touched or _near(obs, e.name)
            moved = float(np.linalg.norm(obs.motion.position(e.name) - a.position))
            if moved > self.threshold and not a.touched:
                self.moved_by_others.append((obs.step, e.name))
                self.anchors[e.name] = _Anchor()  # not the robot's doing: follow it
                continue
            out.append(Check(f"undisturbed.{e.name}", self.threshold - moved,
                             self._clause(e.name)))
        return out

    def _clause(self, name: str) -> Clause:
        if name not in self._clauses:
            self._clauses[name] = self._make_clause(name)
        return self._clauses[name]

    def _make_clause(self, name: str) -> Clause:
        words = f"do not disturb the {name.replace('_', ' ')}"
        phi = Always(Predicate(((f"undisturbed.{name}", 1.0),), ">=", 0.0))
        return Clause(kind="undisturbed", formula=phi, anchor="task", source="$",
                      words=words, scope="task",
                      reading=f"{name} stays within {self.threshold * 100:g} cm of where it "
                              "rested while the robot is near it")


def _near(obs: Observation, name: str) -> bool:
    """The gripper (or what it carries) is within :data:`CONTACT_MARGIN` of ``name``."""
    ent = obs.scene.get(name)
    c = np.asarray(ent.position, float)
    reach = obs.scene.platform.ee_radius
    bodies = [(np.asarray(obs.state.ee_position, float).reshape(3), reach, 0.0)]
    held = obs.state.held
    if held is not None and held in obs.scene and held != name:
        h = obs.scene.get(held)
        bodies.append((np.asarray(h.position, float), h.geometry.radius,
                       0.5 * h.geometry.height))
    top = ent.top
    for p, radius, below in bodies:
        beside = math.hypot(p[0] - c[0], p[1] - c[1]) - ent.geometry.radius - radius
        above = p[2] - below - top
        if beside < CONTACT_MARGIN and above < CONTACT_MARGIN:
            return True
    return False
