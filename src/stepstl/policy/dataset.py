"""The demonstration data set on disk, in the LeRobot conventions (numpy only).

Layout of a data set folder ``DIR`` (LeRobot v2.1 names; plain files, see below)::

    DIR/meta/info.json        fps, features (dtype, shape, names), totals, paths, the recording
    DIR/meta/episodes.jsonl   one line per episode: episode_index, tasks, length, layout_seed
    DIR/meta/tasks.jsonl      task_index -> task text
    DIR/meta/stats.json       per feature: mean, std, min, max (images per channel, in [0, 1])
    DIR/data/chunk-000/episode_000000.npz   one file per episode, one array per feature

Per-frame features (``T`` frames of an episode):

- ``observation.images.front``, ``observation.images.wrist``: (T, H, W, 3) uint8 RGB;
- ``observation.state``: (T, 5) float32 ``[ee_x, ee_y, ee_z, ee_yaw, gripper_width]`` (m, rad)
  measured *before* the frame's action;
- ``action``: (T, 5) float32 ``[vx, vy, vz, yaw_rate, gripper_width]`` (m/s, rad/s, m), the
  command as the environment applies it (clipped to its limits);
- ``episode_index``, ``frame_index``, ``index`` (global frame), ``task_index``: (T,) int64;
  ``timestamp``: (T,) float32 seconds; ``next.done``: (T,) bool (True on the last frame).

LeRobot itself writes the non-image columns as Parquet and the images as MP4 videos; pyarrow is
not a stepstl dependency, so each episode is one ``.npz`` with every column (images as raw
uint8 arrays). Converting is a loop over ``episodes()`` that hands each frame to
``LeRobotDataset.add_frame``.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from stepstl.errors import OutputExistsError, StepError

CODEBASE_VERSION = "v2.1"
CHUNK_SIZE = 1000
DATA_PATH = "data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}.npz"
STATE_NAMES = ("ee_x", "ee_y", "ee_z", "ee_yaw", "gripper_width")
ACTION_NAMES = ("vx", "vy", "vz", "yaw_rate", "gripper_width")


class DatasetError(StepError, ValueError):
    """A demonstration data set is missing, malformed or inconsistent."""


def image_key(camera: str) -> str:
    """The feature name of a camera's images: ``observation.images.<camera>``."""
    return f"observation.images.{camera}"


@dataclass(frozen=True, eq=False)
class Episode:
    """One recorded episode.

    Attributes:
        images: ``{camera: uint8 (T, H, W, 3)}``.
        state: float32 (T, 5), see :data:`STATE_NAMES`.
        action: float32 (T, 5), see :data:`ACTION_NAMES`.
        layout_seed: the scenario layout seed of the episode.
    """

    images: dict[str, np.ndarray]
    state: np.ndarray
    action: np.ndarray
    layout_seed: int

    def __post_init__(self) -> None:
        t = self.action.shape[0]
        bad = [k for k, v in {"state": self.state, **self.images}.items() if v.shape[0] != t]
        if t == 0 or bad or self.action.shape[1:] != (5,) or self.state.shape[1:] != (5,):
            raise DatasetError(
                f"an episode needs T >= 1 frames of state (T, 5), action (T, 5) and images "
                f"(T, H, W, 3) with the same T; got action {self.action.shape}, state "
                f"{self.state.shape}, images {({k: v.shape for k, v in self.images.items()})}")

    def __len__(self) -> int:
        return int(self.action.shape[0])


@dataclass(frozen=True)
class DatasetInfo:
    """``meta/info.json`` and ``meta/stats.json`` of a data set, read back.

    Attributes:
        root: the folder.
        fps: frames per second (the control rate).
        cameras: camera names, in feature order.
        image_size: ``(width, height)``.
        episodes: number of episodes; frames: number of frames.
        stats: ``{feature: {"mean", "std", "min", "max": list}}``.
        recording: how it was recorded (scenario, seeds, dropped demos, noise).
        digest: sha256 of the metadata and every episode file.
    """

    root: Path
    fps: float
    cameras: tuple[str, ...]
    image_size: tuple[int, int]
    episodes: int
    frames: int
    stats: dict[str, dict[str, list[float]]]
    recording: dict[str, Any]
    digest: str


def _stats(x: np.ndarray, axes: tuple[int, ...]) -> dict[str, list[float]]:
    x = np.asarray(x, np.float64)
    return {"mean": x.mean(axis=axes).tolist(), "std": x.std(axis=axes).tolist(),
            "min": x.min(axis=axes).tolist(), "max": x.max(axis=axes).tolist()}


def write_dataset(root: str | Path, episodes: Sequence[Episode], *, fps: float, task: str,
                  recording: dict[str, Any], overwrite: bool = False) -> DatasetInfo:
    """Write ``episodes`` as a data set folder (see the module docstring).

    Raises:
        OutputExistsError: ``root`` exists and is not empty, and ``overwrite`` is false.
        DatasetError: no episodes, or episodes with different cameras or image sizes.
    """
    root = Path(root)
    if root.exists() and (not root.is_dir() or any(root.iterdir())) and not overwrite:
        raise OutputExistsError(f"{str(root)!r} exists and is not empty; choose another folder, "
                                "delete it, or pass --force to replace the data set")
    if not episodes:
        raise DatasetError("no episodes to write: every demonstration failed or none was asked")
    cams = tuple(episodes[0].images)
    shapes = {e.images[c].shape[1:] for e in episodes for c in cams if c in e.images}
    if any(tuple(e.images) != cams for e in episodes) or len(shapes) != 1:
        raise DatasetError(f"episodes differ in cameras or image sizes: {sorted(shapes)}")
    h, w, _ = next(iter(shapes))
    (root / "meta").mkdir(parents=True, exist_ok=True)
    index = 0
    lines = []
    for i, ep in enumerate(episodes):
        t = len(ep)
        cols: dict[str, np.ndarray] = {image_key(c): np.ascontiguousarray(ep.images[c], np.uint8)
                                       for c in cams}
        cols["observation.state"] = ep.state.astype(np.float32)
        cols["action"] = ep.action.astype(np.float32)
        cols["episode_index"] = np.full(t, i, np.int64)
        cols["frame_index"] = np.arange(t, dtype=np.int64)
        cols["index"] = np.arange(index, index + t, dtype=np.int64)
        cols["task_index"] = np.zeros(t, np.int64)
        cols["timestamp"] = (np.arange(t) / fps).astype(np.float32)
        cols["next.done"] = np.arange(t) == t - 1
        path = root / DATA_PATH.format(episode_chunk=i // CHUNK_SIZE, episode_index=i)
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez(path, **cols)
        index += t
        lines.append({"episode_index": i, "tasks": [task], "length": t,
                      "layout_seed": int(ep.layout_seed)})
    features: dict[str, Any] = {
        image_key(c): {"dtype": "image", "shape": [h, w, 3],
                       "names": ["height", "width", "channel"]} for c in cams}
    features.update({
        "observation.state": {"dtype": "float32", "shape": [5], "names": list(STATE_NAMES)},
        "action": {"dtype": "float32", "shape": [5], "names": list(ACTION_NAMES)},
        "timestamp": {"dtype": "float32", "shape": [1], "names": None},
        "frame_index": {"dtype": "int64", "shape": [1], "names": None},
        "episode_index": {"dtype": "int64", "shape": [1], "names": None},
        "index": {"dtype": "int64", "shape": [1], "names": None},
        "task_index": {"dtype": "int64", "shape": [1], "names": None},
        "next.done": {"dtype": "bool", "shape": [1], "names": None},
    })
    info = {"codebase_version": CODEBASE_VERSION, "robot_type": "stepstl_tabletop_arm",
            "fps": fps, "total_episodes": len(episodes), "total_frames": index,
            "total_tasks": 1, "chunks_size": CHUNK_SIZE,
            "total_chunks": (len(episodes) - 1) // CHUNK_SIZE + 1,
            "splits": {"train": f"0:{len(episodes)}"}, "data_path": DATA_PATH,
            "video_path": None, "features": features,
            "stepstl": {"storage": "npz (one file per episode, images as uint8 arrays)",
                        "cameras": list(cams), **recording}}
    stats = {image_key(c): _stats(np.concatenate([e.images[c] for e in episodes]) / 255.0,
                                  (0, 1, 2)) for c in cams}
    stats["observation.state"] = _stats(np.concatenate([e.state for e in episodes]), (0,))
    stats["action"] = _stats(np.concatenate([e.action for e in episodes]), (0,))
    (root / "meta" / "info.json").write_text(json.dumps(info, indent=1) + "\n", encoding="utf-8")
    (root / "meta" / "stats.json").write_text(json.dumps(stats, indent=1) + "\n",
                                              encoding="utf-8")
    (root / "meta" / "episodes.jsonl").write_text(
        "".join(json.dumps(x) + "\n" for x in lines), encoding="utf-8")
    (root / "meta" / "tasks.jsonl").write_text(json.dumps({"task_index": 0, "task": task}) + "\n",
                                               encoding="utf-8")
    return read_info(root)


def read_info(root: str | Path) -> DatasetInfo:
    """Read a data set's metadata and compute its digest.

    Raises:
        DatasetError: the folder is not a data set written by :func:`write_dataset`.
    """
    root = Path(root)
    path = root / "meta" / "info.json"
    if not path.is_file():
        raise DatasetError(f"{str(root)!r} is not a demonstration data set (no meta/info.json); "
                           "record one with: stepstl demos record --out DIR")
    try:
        info = json.loads(path.read_text(encoding="utf-8"))
        stats = json.loads((root / "meta" / "stats.json").read_text(encoding="utf-8"))
        cams = tuple(info["stepstl"]["cameras"])
        h, w, _ = info["features"][image_key(cams[0])]["shape"]
        n = int(info["total_episodes"])
    except (OSError, ValueError, KeyError, IndexError, TypeError) as exc:
        raise DatasetError(f"{str(root)!r}: unreadable data set metadata ({exc}); record it "
                           "again with stepstl demos record") from None
    digest = hashlib.sha256()
    for name in ("info.json", "stats.json", "episodes.jsonl"):
        digest.update((root / "meta" / name).read_bytes())
    for i in range(n):
        f = root / DATA_PATH.format(episode_chunk=i // CHUNK_SIZE, episode_index=i)
        if not f.is_file():
            raise DatasetError(f"{str(root)!r}: episode file {str(f)!r} is missing")
        digest.update(f.read_bytes())
    return DatasetInfo(root=root, fps=float(info["fps"]), cameras=cams, image_size=(w, h),
                       episodes=n, frames=int(info["total_frames"]), stats=stats,
                       recording=dict(info["stepstl"]), digest=digest.hexdigest())


def episodes(root: str | Path) -> Iterator[dict[str, np.ndarray]]:
    """Every episode's columns, ``{feature: (T, ...)}``, in episode order."""
    info = read_info(root)
    for i in range(info.episodes):
        f = Path(root) / DATA_PATH.format(episode_chunk=i // CHUNK_SIZE, episode_index=i)
        with np.load(f, allow_pickle=False) as z:
            yield {k: z[k] for k in z.files}
