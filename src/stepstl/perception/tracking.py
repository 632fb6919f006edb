"""Perception in the closed loop: an environment wrapper whose ``observe()`` is perceived.

:class:`PerceivedEnv` wraps any environment that renders RGB-D frames (``stepstl.sim``'s
``TabletopEnv``) and keeps the runtime loop's :class:`~stepstl.runtime.loop.Env` protocol
(``reset``/``step``/``observe``/``robot_state``), so the loop, its reference re-binding and its
recall snapshots (``Feedback.scene`` is ``env.observe()`` at the failing step) all run on
perceived poses without knowing it.

Rate: the scene is perceived at reset and then every ``PerceptionConfig.every`` control steps;
between updates the last estimate is held. An entity that a new frame does not show, or shows
with more than ``max_occluded`` of its outline against a nearer surface (the arm in front of
it, a cube on it), keeps its previous estimate too.

The carried object: while the gripper reports an object as held (``robot_state().held``, the
finger-contact sensor), that object's pose *follows the gripper*: at the step the grasp begins,
the offset between its last perceived centre and the tool centre point is fixed, and from then
on its position is the tool centre point plus that offset, on every step (not only on updates);
its yaw is held. ``robot_state().held_offset`` is that perceived offset, not the simulator's.
After release the followed pose is held until a frame shows the object clearly again.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from stepstl.errors import PerceptionError
from stepstl.perception.interfaces import (
    LabelChannelLabeler,
    Labeler,
    SegmentationChannelSegmenter,
    Segmenter,
)
from stepstl.perception.pipeline import detect
from stepstl.world import Entity, Pose, Scene

#: Categories an object let go of above falls into (onto their floor, FLOOR above their bottom).
HOLLOW = ("bowl", "mug", "cup", "tray", "chest", "basket", "bin")
FLOOR = 0.005

log = logging.getLogger(__name__)

PERCEPTION_MODES = ("camera", "truth")


@dataclass(frozen=True)
class PerceptionConfig:
    """Settings of :class:`PerceivedEnv`.

    Attributes:
        camera: the camera perceived from (``front``, ``top``, ``wrist``).
        image_size: ``(width, height)`` of the perceived frames.
        every: control steps between perception updates (1 = every step).
        max_occluded: an entity whose outline borders a nearer surface over more than this
            fraction keeps its previous estimate.
    """

    camera: str = "front"
    image_size: tuple[int, int] = (320, 240)
    every: int = 10
    max_occluded: float = 0.25

    def __post_init__(self) -> None:
        if not isinstance(self.every, int) or self.every < 1:
            raise PerceptionError(f"PerceptionConfig.every must be an integer >= 1 (steps "
                                  f"between updates), got {self.every!r}")
        if len(self.image_size) != 2 or min(self.image_size) < 8:
            raise PerceptionError(f"PerceptionConfig.image_size must be (width, height) >= 8, "
                                  f"got {self.image_size!r}")
        if not 0.0 <= self.max_occluded <= 1.0:
            raise PerceptionError(f"PerceptionConfig.max_occluded must be in [0, 1], got "
                                  f"{self.max_occluded!r}")
        object.__setattr__(self, "image_size", tuple(int(v) for v in self.image_size))


@dataclass(frozen=True)
class PerceptionUpdate:
    """One perception update, for the run report.

    Attributes:
        step: control steps since reset.
        seen: entities the frame localized (their estimates were taken).
        held_back: entities the frame showed too occluded (previous estimate kept).
        missing: entities of the scene the frame did not show at all.
        followed: the entity following the gripper, if any.
        errors: position error (m) of every entity of the scene against ground truth, when
            the wrapped environment can tell (simulation); empty otherwise.
    """

    step: int
    seen: tuple[str, ...]
    held_back: tuple[str, ...] = ()
    missing: tuple[str, ...] = ()
    followed: str | None = None
    errors: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"step": self.step, "seen": list(self.seen), "held_back": list(self.held_back),
                "missing": list(self.missing), "followed": self.followed,
                "errors": {k: round(v, 6) for k, v in self.errors.items()}}


class PerceivedEnv:
    """An environment whose ``observe()`` is the perceived scene (see the module docstring).

    Args:
        env: the wrapped environment; needs ``reset``, ``step``, ``robot_state``,
            ``platform()`` and ``camera_frame(camera, size)``; ``label_texts()`` when no
            ``labeler`` is given; ``observe()`` (ground truth) is used only for
            :attr:`updates`' errors.
        config: camera, image size and update rate (kept as ``perception_config``; other
            attributes, ``config`` included, are the wrapped environment's).
        segmenter: instance masks (default: the frame's segmentation channel).
        labeler: what each mask shows (default: the simulator's label channel).

    Raises:
        PerceptionError: (at reset) the first frame showed no entity.
    """

    def __init__(self, env: Any, config: PerceptionConfig | None = None, *,
                 segmenter: Segmenter | None = None, labeler: Labeler | None = None) -> None:
        self.env = env
        self.perception_config = config or PerceptionConfig()
        self.segmenter = segmenter or SegmentationChannelSegmenter()
        self._labeler = labeler
        self.updates: list[PerceptionUpdate] = []
        self._entities: dict[str, Entity] = {}
        self._steps = 0
        self._follow: tuple[str, np.ndarray] | None = None  # (name, offset from the tcp)

    # ------------------------------------------------------------------ the Env protocol
    def reset(self, *, seed: int | None = None, options: dict | None = None) -> Any:
        """Reset the wrapped environment and perceive the first scene."""
        out = self.env.reset(seed=seed, options=options)
        self.start()
        return out

    def start(self) -> None:
        """Forget every estimate and perceive now (for an environment reset elsewhere).

        Raises:
            PerceptionError: the frame showed no entity.
        """
        self._entities.clear()
        self.updates.clear()
        self._steps = 0
        self._follow = None
        self.update()
        if not self._entities:
            raise PerceptionError(
                f"perception from camera {self.perception_config.camera!r} found no object at "
                f"reset; check the camera (one of the scenario's), or use --perception truth")

    def step(self, action: np.ndarray) -> Any:
        """Step the wrapped environment; perceive again every ``perception_config.every`` steps."""
        out = self.env.step(action)
        self._steps += 1
        self._track_grasp()
        if self._steps % self.perception_config.every == 0:
            self.update()
        return out

    def observe(self) -> Scene:
        """The perceived scene: held estimates, the carried object following the gripper."""
        self._track_grasp()
        ents = dict(self._entities)
        if self._follow is not None:
            name, offset = self._follow
            tcp = np.asarray(self.env.robot_state().ee_position, float)
            e = ents[name]
            ents[name] = replace(e, pose=Pose(tuple(float(v) for v in tcp + offset), e.pose.yaw))
            self._entities[name] = ents[name]
        return Scene(entities=tuple(ents.values()), platform=self.env.platform())

    def robot_state(self) -> Any:
        """The wrapped robot state with the perceived ``held_offset``."""
        state = self.env.robot_state()
        self._track_grasp(state)
        if self._follow is not None and state.held == self._follow[0]:
            return replace(state, held_offset=tuple(float(v) for v in self._follow[1]))
        if state.held is not None:  # held but never perceived: grip at the centre
            return replace(state, held_offset=(0.0, 0.0, 0.0))
        return state

    def __getattr__(self, name: str) -> Any:  # camera_frame, renderer, close, ... pass through
        if name == "env":
            raise AttributeError(name)
        return getattr(self.env, name)

    # ------------------------------------------------------------------------- internals
    @property
    def labeler(self) -> Labeler:
        if self._labeler is None:
            texts = getattr(self.env, "label_texts", None)
            if not callable(texts):
                raise PerceptionError(
                    f"{type(self.env).__name__} has no label channel (label_texts()); pass a "
                    f"labeler to PerceivedEnv (e.g. HeuristicLabeler() or a VLMLabeler)")
            self._labeler = LabelChannelLabeler(texts())
        return self._labeler

    @property
    def steps(self) -> int:
        """Control steps since reset."""
        return self._steps

    def _track_grasp(self, state: Any = None) -> None:
        state = state if state is not None else self.env.robot_state()
        held = state.held
        if self._follow is not None and held != self._follow[0]:
            # released: the followed pose, settled onto what is beneath it (the object falls;
            # the open jaws above it often hide it from the camera), is held until seen again
            name = self._follow[0]
            self._follow = None
            if name in self._entities:
                self._entities[name] = self._landed(self._entities[name])
        if held is not None and self._follow is None and held in self._entities:
            pos = np.asarray(self._entities[held].pose.position, float)
            self._follow = (held, pos - np.asarray(state.ee_position, float))

    def _landed(self, e: Entity) -> Entity:
        """``e`` resting on the highest surface under its centre: a receptacle's floor, another
        entity's top, or the table (what it fell onto once let go of)."""
        x, y, z = e.pose.position
        half = 0.5 * e.geometry.height
        level = float(self.env.platform().table_height)
        for other in self._entities.values():
            if other.name == e.name or other.geometry.height <= 0:
                continue
            if math.hypot(x - other.position[0], y - other.position[1]) >= other.geometry.radius:
                continue
            bottom = float(other.position[2]) - 0.5 * other.geometry.height
            surface = bottom + FLOOR if other.label.category in HOLLOW else float(other.top)
            if surface <= z - half + 1e-3:
                level = max(level, surface)
        if z - half <= level:
            return e
        return replace(e, pose=Pose((x, y, level + half), e.pose.yaw))

    def update(self) -> PerceptionUpdate:
        """Perceive one frame now and merge it into the held estimates."""
        cfg = self.perception_config
        frame = self.env.camera_frame(cfg.camera, cfg.image_size)
        platform = self.env.platform()
        dets = detect(frame, self.segmenter, self.labeler, table_height=platform.table_height)
        followed = self._follow[0] if self._follow is not None else None
        seen, held_back = [], []
        for d in dets:
            name = d.label.name
            if name == followed:
                held_back.append(name)  # in the gripper: the followed pose is better
            elif name in self._entities and d.occluded > cfg.max_occluded:
                held_back.append(name)
            else:
                self._entities[name] = d.entity()
                seen.append(name)
        shown = {d.label.name for d in dets}
        missing = tuple(n for n in self._entities if n not in shown)
        errors: dict[str, float] = {}
        truth_of = getattr(self.env, "observe", None)
        if callable(truth_of):
            truth = truth_of()
            scene = self.observe() if self._entities else None
            if scene is not None:
                for e in scene.entities:
                    if e.name in truth:
                        errors[e.name] = float(np.linalg.norm(
                            np.subtract(e.pose.position, truth.get(e.name).pose.position)))
        upd = PerceptionUpdate(self._steps, tuple(seen), tuple(held_back), missing, followed,
                               errors)
        self.updates.append(upd)
        log.debug("perception at step %d: %d seen, %d held back, %d missing", self._steps,
                  len(seen), len(held_back), len(missing))
        return upd
