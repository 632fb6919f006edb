"""Demonstration recording (state, front and wrist images, actions) and episode videos."""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from stepstl.errors import SimError, fresh_output, require_package
from stepstl.sim.env import TabletopEnv

log = logging.getLogger(__name__)

#: Observation keys stored as the state of every recorded step.
STATE_KEYS = ("ee_pos", "ee_yaw", "ee_vel", "ee_yaw_rate", "gripper_width", "object_pos",
              "object_yaw", "contact_robot", "grasped", "joint_pos", "time")


@dataclass(frozen=True, eq=False)
class Demo:
    """A recorded demonstration, ``T`` steps.

    Attributes:
        state: ``{key: array (T, ...)}`` for the keys of :data:`STATE_KEYS`; the observation
            *before* each action.
        actions: shape (T, 5).
        images: ``{camera: uint8 array (T, H, W, 3)}``.
        meta: scenario name, layout seed, dt, control mode, object names, outcome.
    """

    state: dict[str, np.ndarray]
    actions: np.ndarray
    images: dict[str, np.ndarray]
    meta: dict[str, Any]

    def __len__(self) -> int:
        return int(self.actions.shape[0])


class DemoRecorder:
    """Collects ``(observation, action)`` pairs and writes them to a compressed ``.npz``.

    Use :meth:`start` with the observation returned by ``reset`` and pass :meth:`on_step` as
    the ``on_step`` hook of :class:`stepstl.sim.scripted.ScriptedSkills` (or call it after
    each ``env.step``).

    Args:
        env: the environment being recorded.
        cameras: cameras whose images are stored with every step.
        size: image ``(width, height)``.
    """

    def __init__(self, env: TabletopEnv, cameras: tuple[str, ...] = ("front", "wrist"),
                 size: tuple[int, int] = (128, 128)) -> None:
        self.env = env
        self.cameras = tuple(cameras)
        self.size = size
        self._state: dict[str, list[np.ndarray]] = {k: [] for k in STATE_KEYS}
        self._images: dict[str, list[np.ndarray]] = {c: [] for c in self.cameras}
        self._actions: list[np.ndarray] = []
        self._last: dict[str, np.ndarray] | None = None
        self._last_images: dict[str, np.ndarray] = {}

    def _snap(self, obs: dict[str, np.ndarray]) -> None:
        self._last = {k: np.array(obs[k]) for k in STATE_KEYS}
        r = self.env.renderer(self.size)
        self._last_images = {c: r.rgb(self.env.data, c) for c in self.cameras}

    def start(self, obs: dict[str, np.ndarray]) -> None:
        """Begin with the observation from ``reset``."""
        self._snap(obs)

    def on_step(self, obs: dict[str, np.ndarray], action: np.ndarray) -> None:
        """Record the previous observation with ``action``, then remember ``obs``."""
        if self._last is None:
            raise SimError("DemoRecorder.on_step called before start(obs); call "
                           "recorder.start(obs) with the observation returned by env.reset()")
        for k in STATE_KEYS:
            self._state[k].append(self._last[k])
        for c in self.cameras:
            self._images[c].append(self._last_images[c])
        self._actions.append(np.asarray(action, dtype=np.float64).copy())
        self._snap(obs)

    def demo(self, **meta: Any) -> Demo:
        """The recording so far, with extra metadata."""
        if not self._actions:
            raise SimError("nothing recorded: no steps were taken after start()")
        info = {"scenario": self.env.scenario.name, "layout_seed": self.env.layout_seed,
                "dt": self.env.config.dt, "control": self.env.config.control,
                "objects": list(self.env.index.object_names), "cameras": list(self.cameras)}
        info.update(meta)
        return Demo(state={k: np.stack(v) for k, v in self._state.items()},
                    actions=np.stack(self._actions),
                    images={c: np.stack(v) for c, v in self._images.items()}, meta=info)

    def save(self, path: str | Path, *, overwrite: bool = False, **meta: Any) -> Path:
        """Write the recording to ``path`` (``.npz``, compressed) and return the path.

        Raises:
            OutputExistsError: ``path`` exists and ``overwrite`` is false.
        """
        return save_demo(self.demo(**meta), path, overwrite=overwrite)


def save_demo(demo: Demo, path: str | Path, *, overwrite: bool = False) -> Path:
    """Write a :class:`Demo` as a compressed ``.npz``; refuses to replace a file unasked."""
    path = fresh_output(path, overwrite=overwrite)
    arrays = {f"state/{k}": v for k, v in demo.state.items()}
    arrays.update({f"image/{c}": v for c, v in demo.images.items()})
    arrays["actions"] = demo.actions
    arrays["meta"] = np.array(json.dumps(demo.meta))
    np.savez_compressed(path, **arrays)
    return path


def load_demo(path: str | Path) -> Demo:
    """Read a file written by :func:`save_demo`.

    Raises:
        SimError: the file is missing or not a stepstl demo.
    """
    path = Path(path)
    if not path.is_file():
        raise SimError(f"demo file {str(path)!r} does not exist")
    with np.load(path, allow_pickle=False) as z:
        if "actions" not in z or "meta" not in z:
            raise SimError(f"{str(path)!r} is not a stepstl demo (no 'actions'/'meta' arrays)")
        state = {k[6:]: z[k] for k in z.files if k.startswith("state/")}
        images = {k[6:]: z[k] for k in z.files if k.startswith("image/")}
        return Demo(state=state, actions=z["actions"], images=images,
                    meta=json.loads(str(z["meta"])))


class VideoRecorder:
    """Frames from one or more cameras, side by side, written with imageio.

    Args:
        env: the environment.
        cameras: cameras tiled left to right.
        size: per-camera ``(width, height)``.
        every: keep one frame in ``every`` control steps.
    """

    def __init__(self, env: TabletopEnv, cameras: tuple[str, ...] = ("front", "wrist"),
                 size: tuple[int, int] = (320, 240), every: int = 2) -> None:
        self.env, self.cameras, self.size, self.every = env, tuple(cameras), size, max(1, every)
        self.frames: list[np.ndarray] = []
        self._n = 0

    def capture(self) -> None:
        """Append the current view."""
        r = self.env.renderer(self.size, shadows=True)
        self.frames.append(np.concatenate([r.rgb(self.env.data, c) for c in self.cameras], axis=1))

    def on_step(self, obs: dict, action: np.ndarray) -> None:
        """Step hook: capture every ``every``-th step."""
        if self._n % self.every == 0:
            self.capture()
        self._n += 1

    def save(self, path: str | Path, *, overwrite: bool = False) -> Path:
        """Write an ``.mp4`` (needs imageio-ffmpeg) or ``.gif`` at real-time speed.

        Raises:
            OutputExistsError: ``path`` exists and ``overwrite`` is false.
        """
        if not self.frames:
            raise SimError("no video frames captured")
        iio = require_package("imageio", extra="sim", purpose="writing videos")
        path = fresh_output(path, overwrite=overwrite)
        fps = 1.0 / (self.env.config.dt * self.every)
        try:
            if path.suffix.lower() == ".gif":
                iio.mimsave(path, self.frames, duration=1.0 / fps, loop=0)
            else:
                iio.mimsave(path, self.frames, fps=fps, macro_block_size=8)
        except (ValueError, RuntimeError, OSError) as exc:
            raise SimError(f"could not write video {str(path)!r}: {exc}; for .mp4 install "
                           f"imageio-ffmpeg (pip install -c constraints.txt imageio-ffmpeg) or "
                           f"write a .gif") from None
        return path
