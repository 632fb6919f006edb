"""The Gymnasium environment over the MuJoCo tabletop.

Action, shape (5,), float:

- ``control="position"``: ``[x, y, z, yaw, gripper_width]`` - a tcp target (m, rad) that the
  reference pose moves toward within the speed limits;
- ``control="velocity"``: ``[vx, vy, vz, yaw_rate, gripper_width]`` (m/s, rad/s), clipped to
  the speed limits and integrated over the control period.

The target is clipped to the workspace box; ``gripper_width`` (m, 0 = closed, 0.084 = open) is
the commanded jaw opening, reached with a force-limited servo (an object in the way stops it).

Observation (a dict; ``N`` objects in scenario order):

- ``ee_pos`` (3,), ``ee_yaw`` (1,), ``ee_vel`` (3,) m/s, ``ee_yaw_rate`` (1,),
  ``gripper_width`` (1,)
- ``object_pos`` (N, 3), ``object_yaw`` (N,), ``object_quat`` (N, 4) (w, x, y, z)
- ``contact_robot`` (N,) int8 - the object touches any robot geom;
  ``grasped`` (N,) int8 - the object touches both finger pads
- ``joint_pos`` (6,), ``time`` (1,) seconds since reset
- per camera ``c`` in ``config.cameras``: ``rgb_c`` (H, W, 3) uint8, and if enabled
  ``depth_c`` (H, W) float32 metres and ``seg_c`` (H, W) int32 object index (-1 background,
  -2 robot)
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from stepstl.errors import SimError, one_of, require_package
from stepstl.sim import objects as obj
from stepstl.sim._mujoco import mujoco
from stepstl.sim.builder import build_model, index_model
from stepstl.sim.control import CartesianController, ControllerConfig, tcp_yaw
from stepstl.sim.render import CameraRenderer
from stepstl.sim.scenario import ScenarioConfig, load_scenario

gym = require_package("gymnasium", extra="sim", purpose="the tabletop Gymnasium environment")
log = logging.getLogger(__name__)

GRIPPER_OPEN = 0.084  #: widest jaw opening (m)
_PALM_RADIUS = 0.062  # half-diagonal of the palm box (0.058 x 0.022 m half-extents)
_FINGER_DEPTH = 0.022  # fingertips below the tcp site (pads end 0.095 m below the gripper body)
#: the palm box's half-extents along / across the jaw axis and its bottom above the tcp site
#: (the box spans 0-0.030 m below the gripper body, the tcp is 0.073 m below it), m
_PALM = (0.058, 0.022, 0.043)
#: (tcp height, reach radius from the base in the table plane), tool pointing down, m: the
#: shoulder-lift/elbow/wrist-1 chain (0.244 + 0.213 m from the shoulder at 0.152 m) carries the
#: wrist 0.165 m above the tcp and 0.085 m inward, with the 0.131 m lateral wrist offset, so
#: r(z) = hypot(0.085 + sqrt(0.457^2 - (z + 0.013)^2), 0.131), rounded down to 5 mm (the IK
#: reaches every direction up to it; tests/sim/test_control.py checks the table).
ARM_REACH = ((0.0, 0.555), (0.05, 0.55), (0.1, 0.54), (0.15, 0.525), (0.2, 0.505),
             (0.25, 0.475), (0.3, 0.435))
_CONTROL_MODES = ("position", "velocity")
_CAMERAS = ("front", "top", "wrist")


@dataclass(frozen=True)
class EnvConfig:
    """Settings of :class:`TabletopEnv`.

    Attributes:
        scenario: a built-in scenario name or a YAML path.
        control: ``"position"`` or ``"velocity"`` (see the module docstring).
        dt: control period (s); a whole number of 2 ms physics steps.
        controller: Cartesian controller settings (speed limits, IK).
        home_pos: tcp position at reset (m).
        home_yaw: tcp yaw at reset (rad).
        settle_time: physics time simulated at reset so objects come to rest (s).
        max_episode_steps: steps before ``truncated`` is set.
        cameras: cameras rendered into every observation (``front``, ``top``, ``wrist``).
        image_size: ``(width, height)`` of rendered images.
        depth: also render depth for those cameras.
        segmentation: also render segmentation for those cameras.
        shadows: render shadows in observation images (slower; videos always have them).
    """

    scenario: str = "tabletop"
    control: str = "position"
    dt: float = 0.02
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    home_pos: tuple[float, float, float] = (0.0, 0.17, 0.28)
    home_yaw: float = 0.0
    settle_time: float = 0.2
    max_episode_steps: int = 1500
    cameras: tuple[str, ...] = ()
    image_size: tuple[int, int] = (128, 128)
    depth: bool = False
    segmentation: bool = False
    shadows: bool = False

    def __post_init__(self) -> None:
        if self.control not in _CONTROL_MODES:
            raise SimError(f"EnvConfig.control must be one of {one_of(_CONTROL_MODES)}, "
                           f"got {self.control!r}")
        n = self.dt / 0.002
        if self.dt <= 0 or abs(n - round(n)) > 1e-9:
            raise SimError(f"EnvConfig.dt must be a positive multiple of the 0.002 s physics step, "
                           f"got {self.dt}")
        bad = [c for c in self.cameras if c not in _CAMERAS]
        if bad:
            raise SimError(f"unknown camera(s) {bad}; expected some of {one_of(_CAMERAS)}")
        if len(self.image_size) != 2 or min(self.image_size) < 8:
            raise SimError(f"EnvConfig.image_size must be (width, height) >= 8, "
                           f"got {self.image_size}")

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> EnvConfig:
        """Build from a mapping (e.g. parsed YAML), rejecting unknown keys."""
        allowed = {f.name for f in fields(cls)}
        extra = set(data) - allowed
        if extra:
            raise SimError(f"unknown EnvConfig key(s) {sorted(extra)}; allowed: {one_of(allowed)}")
        data = dict(data)
        if "controller" in data and isinstance(data["controller"], dict):
            c_allowed = {f.name for f in fields(ControllerConfig)}
            c_extra = set(data["controller"]) - c_allowed
            if c_extra:
                raise SimError(f"unknown controller key(s) {sorted(c_extra)}; allowed: "
                               f"{one_of(c_allowed)}")
            data["controller"] = ControllerConfig(**data["controller"])
        for key in ("home_pos", "cameras", "image_size"):
            if key in data:
                data[key] = tuple(data[key])
        return cls(**data)


class TabletopEnv(gym.Env):
    """A UR3e-like arm with a parallel-jaw gripper over a table of objects.

    Args:
        config: environment settings.
        scenario: an already-loaded scenario; overrides ``config.scenario``.
        render_mode: ``"rgb_array"`` to let :meth:`render` return the front camera.

    Deterministic: the same ``reset(seed=s)`` followed by the same actions gives the same
    observations.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 50}

    def __init__(self, config: EnvConfig | None = None, *, scenario: ScenarioConfig | None = None,
                 render_mode: str | None = None) -> None:
        self.config = config or EnvConfig()
        if render_mode not in (None, "rgb_array"):
            raise SimError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        self.scenario = scenario if scenario is not None else load_scenario(self.config.scenario)
        self.model = build_model(self.scenario, self.scenario.seed)
        self.data = mujoco.MjData(self.model)
        self.index = index_model(self.model, self.scenario)
        self.controller = CartesianController(self.model, self.index, self.config.controller)
        self.n_substeps = round(self.config.dt / self.model.opt.timestep)
        if self.config.controller.mode == "osc":
            # Turn the six position servos into torque motors (force = ctrl, same limits).
            self.model.actuator_gainprm[:6, :] = 0.0
            self.model.actuator_gainprm[:6, 0] = 1.0
            self.model.actuator_biasprm[:6, :] = 0.0
        self._renderers: dict[tuple[int, int, bool], CameraRenderer] = {}
        self._lo = np.array(self.scenario.workspace_lo, float)
        self._hi = np.array(self.scenario.workspace_hi, float)
        home = np.array(self.config.home_pos, float)
        if home.shape != (3,) or np.any(home < self._lo) or np.any(home > self._hi):
            raise SimError(
                f"home_pos {list(self.config.home_pos)} lies outside the workspace "
                f"{list(self._lo)}..{list(self._hi)} of scenario {self.scenario.name!r}; move "
                f"the home pose or widen the scenario's workspace"
            )
        self._gripper_cmd = GRIPPER_OPEN
        self._t0 = 0.0
        self._steps = 0
        self.layout_seed = self.scenario.seed
        n = len(self.index.object_names)
        self._finger_geoms = (
            mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, "finger_left_pad"),
            mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, "finger_right_pad"),
        )
        self._geom_object = np.array(self.index.geom_object + (-1,), dtype=np.int64)
        self._is_robot = np.zeros(self.model.ngeom + 1, dtype=bool)
        self._is_robot[list(self.index.arm_geoms)] = True
        inf = np.inf
        box = gym.spaces.Box
        if self.config.control == "position":
            self.action_space = box(
                low=np.array([*self._lo, -math.pi, 0.0], np.float32),
                high=np.array([*self._hi, math.pi, GRIPPER_OPEN], np.float32), dtype=np.float32)
        else:
            cc = self.config.controller
            v = np.array([cc.max_speed] * 3 + [cc.max_yaw_rate], np.float32)
            self.action_space = box(low=np.array([*-v, 0.0], np.float32),
                                    high=np.array([*v, GRIPPER_OPEN], np.float32), dtype=np.float32)
        spaces: dict[str, Any] = {
            "ee_pos": box(-inf, inf, (3,), np.float64),
            "ee_yaw": box(-math.pi, math.pi, (1,), np.float64),
            "ee_vel": box(-inf, inf, (3,), np.float64),
            "ee_yaw_rate": box(-inf, inf, (1,), np.float64),
            "gripper_width": box(0.0, 0.1, (1,), np.float64),
            "object_pos": box(-inf, inf, (n, 3), np.float64),
            "object_yaw": box(-math.pi, math.pi, (n,), np.float64),
            "object_quat": box(-1.0, 1.0, (n, 4), np.float64),
            "contact_robot": box(0, 1, (n,), np.int8),
            "grasped": box(0, 1, (n,), np.int8),
            "joint_pos": box(-inf, inf, (6,), np.float64),
            "time": box(0.0, inf, (1,), np.float64),
        }
        w, h = self.config.image_size
        for c in self.config.cameras:
            spaces[f"rgb_{c}"] = box(0, 255, (h, w, 3), np.uint8)
            if self.config.depth:
                spaces[f"depth_{c}"] = box(0.0, inf, (h, w), np.float32)
            if self.config.segmentation:
                spaces[f"seg_{c}"] = box(-2, n, (h, w), np.int32)
        self.observation_space = gym.spaces.Dict(spaces)

    # ----------------------------------------------------------------------------- lifecycle
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Draw a layout and put the arm at home.

        Args:
            seed: layout seed; the same seed gives the same scene. ``None`` draws one from the
                environment's generator (seeded by the previous ``reset(seed=...)``).
            options: ``{"layout_seed": int}`` to choose the layout separately from ``seed``.

        Returns:
            ``(observation, info)``; ``info`` holds ``layout_seed``.
        """
        super().reset(seed=seed)
        options = dict(options or {})
        layout_seed = options.pop("layout_seed", None)
        if options:
            raise SimError(f"unknown reset option(s) {sorted(options)}; allowed: 'layout_seed'")
        if layout_seed is None:
            layout_seed = seed if seed is not None else int(self.np_random.integers(2**31 - 1))
        self.layout_seed = int(layout_seed)
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        poses = self.scenario.sample(self.layout_seed)
        for o in self.scenario.objects:
            pos, yaw = poses[o.name]
            quat = np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
            if o.fixed:
                b = self.index.object_bodies[o.name]
                m.body_pos[b] = pos
                m.body_quat[b] = quat
            else:
                a = self.index.object_qpos[o.name]
                d.qpos[a:a + 3] = pos
                d.qpos[a + 3:a + 7] = quat
        q = self.controller.reset(np.array(self.config.home_pos), self.config.home_yaw)
        d.qpos[list(self.index.arm_qpos)] = q
        d.qpos[list(self.index.finger_qpos)] = GRIPPER_OPEN / 2
        d.ctrl[:6] = q if self.config.controller.mode == "ik" else 0.0
        self._gripper_cmd = GRIPPER_OPEN
        d.ctrl[self.index.gripper_actuator] = GRIPPER_OPEN / 2
        mujoco.mj_forward(m, d)
        for _ in range(round(self.config.settle_time / m.opt.timestep)):
            if self.config.controller.mode == "osc":
                d.ctrl[:6] = self.controller.osc_torques(d)
            mujoco.mj_step(m, d)
        self._t0 = float(d.time)
        self._steps = 0
        return self._observation(), {"layout_seed": self.layout_seed}

    def step(self, action):
        """Apply one control period of ``action`` (see the module docstring).

        Returns:
            ``(observation, reward, terminated, truncated, info)``; the reward is 0 (tasks are
            judged by STL monitors and ground-truth checks elsewhere), ``terminated`` is False,
            ``truncated`` is True after ``max_episode_steps``.

        Raises:
            SimError: the action has the wrong shape or is not finite, or the physics diverged.
        """
        a = np.asarray(action, dtype=float)
        if a.shape != (5,) or not np.all(np.isfinite(a)):
            raise SimError(f"action must be 5 finite numbers [x|vx, y|vy, z|vz, yaw|yaw_rate, "
                           f"gripper_width], got shape {a.shape}: {a!r}")
        cfg = self.config
        ctrl = self.controller
        if cfg.control == "position":
            target, yaw = a[:3], float(a[3])
        else:
            cc = cfg.controller
            v = a[:3]
            speed = float(np.linalg.norm(v))
            if speed > cc.max_speed:
                v = v * (cc.max_speed / speed)
            target = ctrl.ref_pos + v * cfg.dt
            yaw = ctrl.ref_yaw + float(np.clip(a[3], -cc.max_yaw_rate, cc.max_yaw_rate)) * cfg.dt
        target = np.clip(target, self._lo, self._hi)
        q = ctrl.track(target, yaw, cfg.dt)
        self.set_gripper(float(a[4]))
        d = self.data
        if cfg.controller.mode == "ik":
            d.ctrl[:6] = q
            mujoco.mj_step(self.model, d, nstep=self.n_substeps)
        else:
            for _ in range(self.n_substeps):
                d.ctrl[:6] = ctrl.osc_torques(d)
                mujoco.mj_step(self.model, d)
        if not np.all(np.isfinite(d.qpos)):
            raise SimError(f"the physics diverged at t={d.time - self._t0:.3f} s (non-finite "
                           f"state); lower the speed limits or report the scenario")
        self._steps += 1
        truncated = self._steps >= cfg.max_episode_steps
        return self._observation(), 0.0, False, truncated, {"layout_seed": self.layout_seed}

    def set_gripper(self, width: float) -> None:
        """Command the jaw opening (m), clipped to ``[0, GRIPPER_OPEN]``."""
        self._gripper_cmd = float(np.clip(width, 0.0, GRIPPER_OPEN))
        self.data.ctrl[self.index.gripper_actuator] = self._gripper_cmd / 2

    # ------------------------------------------------------------------------------- state
    @property
    def time(self) -> float:
        """Seconds since the end of reset."""
        return float(self.data.time - self._t0)

    def tcp_pose(self) -> tuple[np.ndarray, float]:
        """Measured tcp position (3,) and yaw."""
        s = self.index.tcp_site
        return self.data.site_xpos[s].copy(), tcp_yaw(self.data.site_xmat[s])

    def gripper_width(self) -> float:
        """Measured jaw opening (m)."""
        return float(sum(self.data.qpos[a] for a in self.index.finger_qpos))

    def object_pose(self, name: str) -> tuple[np.ndarray, float]:
        """Live position (3,) and yaw of an object (its bounding-box centre)."""
        if name not in self.index.object_bodies:
            raise SimError(f"no object {name!r} in scenario {self.scenario.name!r}; objects: "
                           f"{one_of(self.index.object_names)}")
        b = self.index.object_bodies[name]
        return self.data.xpos[b].copy(), tcp_yaw(self.data.xmat[b])

    def contacts(self) -> tuple[np.ndarray, np.ndarray]:
        """Per object: touches the robot, touches both finger pads; two (N,) int8 arrays."""
        n = len(self.index.object_names)
        robot = np.zeros(n, np.int8)
        left = np.zeros(n, bool)
        right = np.zeros(n, bool)
        d = self.data
        if d.ncon:
            g1 = d.contact.geom1[: d.ncon]
            g2 = d.contact.geom2[: d.ncon]
            for a, b in ((g1, g2), (g2, g1)):
                oa = self._geom_object[a]
                hit = (oa >= 0) & self._is_robot[b]
                robot[oa[hit]] = 1
                left[oa[(oa >= 0) & (b == self._finger_geoms[0])]] = True
                right[oa[(oa >= 0) & (b == self._finger_geoms[1])]] = True
        return robot, (left & right).astype(np.int8)

    def _observation(self) -> dict[str, np.ndarray]:
        d, m, ix = self.data, self.model, self.index
        s = ix.tcp_site
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_SITE, s, vel, 0)
        bodies = [ix.object_bodies[n] for n in ix.object_names]
        xmat = d.xmat[bodies].reshape(-1, 3, 3)
        robot, grasped = self.contacts()
        obs: dict[str, np.ndarray] = {
            "ee_pos": d.site_xpos[s].copy(),
            "ee_yaw": np.array([tcp_yaw(d.site_xmat[s])]),
            "ee_vel": vel[3:].copy(),
            "ee_yaw_rate": vel[2:3].copy(),
            "gripper_width": np.array([self.gripper_width()]),
            "object_pos": d.xpos[bodies].copy().reshape(-1, 3),
            "object_yaw": np.arctan2(xmat[:, 1, 0], xmat[:, 0, 0]),
            "object_quat": d.xquat[bodies].copy().reshape(-1, 4),
            "contact_robot": robot,
            "grasped": grasped,
            "joint_pos": d.qpos[list(ix.arm_qpos)].copy(),
            "time": np.array([self.time]),
        }
        if self.config.cameras:
            r = self.renderer()
            for c in self.config.cameras:
                obs[f"rgb_{c}"] = r.rgb(d, c)
                if self.config.depth:
                    obs[f"depth_{c}"] = r.depth(d, c)
                if self.config.segmentation:
                    obs[f"seg_{c}"] = r.segmentation(d, c)
        return obs

    # ------------------------------------------------------------------- world and perception
    def platform(self):
        """The :class:`stepstl.world.Platform` of this environment.

        ``ee_radius`` is the palm's half-diagonal (the gripper's footprint in the table plane)
        and ``gripper_max_width`` the widest jaw opening.
        """
        from stepstl.world import Platform

        return Platform(
            workspace_lo=tuple(self.scenario.workspace_lo),
            workspace_hi=tuple(self.scenario.workspace_hi),
            table_height=0.0, dt=self.config.dt, home=tuple(self.config.home_pos),
            max_speed=self.config.controller.max_speed, ee_radius=_PALM_RADIUS,
            gripper_max_width=GRIPPER_OPEN, finger_depth=_FINGER_DEPTH, base=(0.0, 0.0, 0.0),
            reach=ARM_REACH, palm=_PALM,
        )

    def mask_labels(self) -> dict[int, Any]:
        """``{object index: MaskLabel}`` from the scenario (names, colours, roles, geometry).

        This is the simulator's labeler table: the object index is the value in the
        segmentation image.
        """
        from stepstl.perception import MaskLabel
        from stepstl.world import Geometry, Label, Role

        out = {}
        for i, o in enumerate(self.scenario.objects):
            shape, size = object_geometry(self.scenario, o.name)
            out[i] = MaskLabel(name=o.name, label=Label(o.kind, o.color), role=Role(o.role),
                               geometry=Geometry(shape, size))
        return out

    def observe(self):
        """The live :class:`stepstl.world.Scene` (ground-truth poses from the simulator).

        Entities are the scenario's objects in order: name, ``Label(kind, colour)``, role,
        geometry and the current pose of the bounding-box centre with its yaw.
        """
        from stepstl.world import Entity, Pose, Scene

        ents = []
        for lab in self.mask_labels().values():
            pos, yaw = self.object_pose(lab.name)
            ents.append(Entity(name=lab.name, label=lab.label, role=lab.role,
                               geometry=lab.geometry,
                               pose=Pose(tuple(float(v) for v in pos), float(yaw))))
        return Scene(entities=tuple(ents), platform=self.platform())

    def robot_state(self):
        """The :class:`stepstl.world.RobotState` sample now (``held`` = the grasped object)."""
        from stepstl.world import RobotState

        s = self.index.tcp_site
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(self.model, self.data, mujoco.mjtObj.mjOBJ_SITE, s, vel, 0)
        _, grasped = self.contacts()
        held = [n for n, g in zip(self.index.object_names, grasped) if g]
        tcp = self.data.site_xpos[s].copy()
        offset = (0.0, 0.0, 0.0)
        if held:
            pos, _ = self.object_pose(held[0])
            offset = tuple(float(v) for v in np.asarray(pos) - tcp)
        return RobotState(ee_position=tcp, ee_velocity=vel[3:].copy(),
                          gripper_width=np.array(self.gripper_width()),
                          held=held[0] if held else None, held_offset=offset)

    def camera_frame(self, camera: str = "top", size: tuple[int, int] | None = None):
        """Render an RGB-D frame with segmentation and calibration from ``camera``.

        Args:
            camera: ``front``, ``top`` or ``wrist``.
            size: ``(width, height)``; defaults to ``config.image_size``.

        Returns:
            A :class:`stepstl.perception.RGBDFrame` whose segmentation holds object indices.
        """
        from stepstl.perception import RGBDFrame

        if camera not in _CAMERAS:
            raise SimError(f"unknown camera {camera!r}; expected one of {one_of(_CAMERAS)}")
        r = self.renderer(size)
        d = self.data
        return RGBDFrame(rgb=r.rgb(d, camera), depth=r.depth(d, camera),
                         intrinsics=r.intrinsics(camera), extrinsics=r.extrinsics(d, camera),
                         segmentation=r.segmentation(d, camera), camera=camera)

    def label_texts(self) -> dict[int, Any]:
        """``{object index: Label(kind, colour)}``: the simulator's label channel (words only).

        This is what a perfect labeler would say about each segmentation id; the pipeline
        derives names and roles from these words and the geometry from the points
        (:class:`stepstl.perception.LabelChannelLabeler`).
        """
        from stepstl.world import Label

        return {i: Label(o.kind, o.color) for i, o in enumerate(self.scenario.objects)}

    def perceive(self, camera: str = "top", size: tuple[int, int] | None = (256, 256),
                 labeler: Any = None, segmenter: Any = None):
        """A :class:`stepstl.world.Scene` from rendered RGB-D + segmentation (not ground truth).

        Runs the perception pipeline (:func:`stepstl.perception.perceive`) on a frame from
        ``camera``: the segmentation channel is the segmenter and the label channel (kind and
        colour words, :meth:`label_texts`) the labeler, unless others are given. Poses and
        sizes come from the back-projected points; objects the camera does not see are missing.
        """
        from stepstl.perception import LabelChannelLabeler, SegmentationChannelSegmenter, perceive

        frame = self.camera_frame(camera, size)
        return perceive(frame, segmenter or SegmentationChannelSegmenter(),
                        labeler or LabelChannelLabeler(self.label_texts()), self.platform())

    # ---------------------------------------------------------------------------- rendering
    def renderer(self, size: tuple[int, int] | None = None,
                 shadows: bool | None = None) -> CameraRenderer:
        """An offscreen renderer, created lazily and cached.

        Args:
            size: ``(width, height)``; ``None`` is ``config.image_size`` (the observation
                renderer).
            shadows: ``None`` uses ``config.shadows``.
        """
        w, h = size or self.config.image_size
        sh = self.config.shadows if shadows is None else bool(shadows)
        key = (w, h, sh)
        r = self._renderers.get(key)
        if r is None:
            if len(self._renderers) >= 4:  # keep GL contexts bounded
                old = next(iter(self._renderers))
                self._renderers.pop(old).close()
            r = CameraRenderer(self.model, w, h, self.index.geom_object, self.index.arm_geoms,
                               shadows=sh)
            self._renderers[key] = r
        return r

    def render(self) -> np.ndarray | None:
        """The front camera image (H, W, 3) when ``render_mode == "rgb_array"``."""
        if self.render_mode != "rgb_array":
            return None
        return self.renderer().rgb(self.data, "front")

    def close(self) -> None:
        """Release renderers."""
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()


def make_env(scenario: str | Path | ScenarioConfig = "tabletop", *,
             render_mode: str | None = None, **overrides: Any) -> TabletopEnv:
    """Convenience constructor: ``make_env("stack3", cameras=("front",))``.

    Args:
        scenario: a built-in scenario name, a scenario YAML path or a loaded scenario.
        render_mode: ``None`` or ``"rgb_array"`` (:meth:`TabletopEnv.render` returns the
            front camera).
        **overrides: :class:`EnvConfig` fields.

    Raises:
        SimError: an override is not an :class:`EnvConfig` field, or a bad ``render_mode``.
        ScenarioError: the scenario cannot be loaded.
    """
    if isinstance(scenario, ScenarioConfig):
        cfg = EnvConfig.from_dict(overrides)
        return TabletopEnv(replace(cfg, scenario=scenario.name), scenario=scenario,
                           render_mode=render_mode)
    cfg = EnvConfig.from_dict({"scenario": str(scenario), **overrides})
    return TabletopEnv(cfg, render_mode=render_mode)


def env_id(scenario: str) -> str:
    """The Gymnasium id of a built-in scenario: ``stepstl/PickPlace-v0`` for ``pick_place``."""
    return "stepstl/" + "".join(w[:1].upper() + w[1:] for w in scenario.split("_")) + "-v0"


def register_envs() -> tuple[str, ...]:
    """Register one Gymnasium id per built-in scenario (idempotent); returns the ids.

    ``stepstl/Tabletop-v0`` is the full tabletop; the others are ``env_id(name)``. Keyword
    arguments of ``gymnasium.make`` go to :func:`make_env` (``render_mode``, ``control``,
    ``cameras``, ...). Importing ``stepstl.sim.env`` registers them;
    ``gymnasium.make("stepstl.sim.env:stepstl/Stack3-v0")`` imports and makes in one call.
    """
    from stepstl.sim.scenario import builtin_scenarios

    ids = []
    for name in builtin_scenarios():
        eid = env_id(name)
        if eid not in gym.registry:
            gym.register(id=eid, entry_point="stepstl.sim.env:make_env",
                         kwargs={"scenario": name})
        ids.append(eid)
    return tuple(ids)


def object_geometry(scenario: ScenarioConfig, name: str) -> tuple[str, tuple[float, ...]]:
    """``(shape, size)`` of a scenario object in ``stepstl.world.Geometry`` terms."""
    spec = scenario.spec(name)
    return obj.kind_info(spec.kind).shape, obj.geometry_size(spec.kind, spec.size)


register_envs()
