"""Seeded behaviour cloning on a demonstration data set, and checkpoints.

:func:`train` splits the data set by episode (the last ``val_fraction`` of the episodes
validate), normalizes states and actions with the training split's mean and std, and fits
:class:`~stepstl.policy.model.PolicyNet` with Adam on the mean squared error of the normalized
action, augmenting images with random shifts (pad and crop, DrQ). Deterministic on CPU for a
seed and thread count. :func:`save_checkpoint` writes weights, configs, normalization stats,
the data set's digest and the training log; :func:`load_policy` reads it back as a
:class:`Policy` whose :meth:`Policy.act` maps one observation to one action.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from stepstl.errors import fresh_output
from stepstl.policy.dataset import DatasetError, episodes, image_key, read_info
from stepstl.policy.model import ModelConfig, PolicyNet

FORMAT = "stepstl-policy/1"


@dataclass(frozen=True)
class TrainConfig:
    """Training settings.

    Attributes:
        epochs: passes over the training frames.
        batch_size: frames per step.
        lr: Adam learning rate (cosine-decayed to 10 % over the run).
        weight_decay: Adam weight decay.
        val_fraction: share of the episodes held out for validation (at least one when the
            data set has two or more episodes; 0 for none).
        shift: random image shift, pixels (0: no augmentation).
        seed: torch and numpy seed.
        threads: torch intra-op threads.
        frame_stride: train on every k-th frame (50 Hz demonstrations change little from one
            frame to the next: 2 halves an epoch's cost for most of its information).
        gripper_weight: weight of the gripper command in the loss (the other four are 1): the
            close decision is a few frames per demonstration, and the whole grasp hangs on it.
    """

    epochs: int = 8
    batch_size: int = 64
    lr: float = 1e-3
    weight_decay: float = 1e-5
    val_fraction: float = 0.1
    shift: int = 4
    seed: int = 0
    threads: int = 2
    frame_stride: int = 2
    gripper_weight: float = 4.0

    def __post_init__(self) -> None:
        if self.epochs < 1 or self.batch_size < 1 or not self.lr > 0 or self.threads < 1 \
                or not 0 <= self.val_fraction < 1 or self.shift < 0 or self.frame_stride < 1 \
                or self.gripper_weight < 0:
            raise DatasetError(f"TrainConfig needs epochs, batch_size, threads, frame_stride "
                               f">= 1, lr > 0, 0 <= val_fraction < 1, shift, gripper_weight "
                               f">= 0; got {self}")


@dataclass(frozen=True)
class EpochLog:
    """One epoch: mean training loss, validation loss (nan without validation), seconds."""

    epoch: int
    train_loss: float
    val_loss: float
    seconds: float


@dataclass(frozen=True)
class TrainResult:
    """What :func:`train` returns: the policy and its log."""

    policy: Policy
    log: tuple[EpochLog, ...]
    train_episodes: tuple[int, ...]
    val_episodes: tuple[int, ...]


@dataclass(frozen=True)
class Normalization:
    """Mean and std of the state and the action, (5,) each; a std floor keeps constant
    dimensions finite."""

    state_mean: tuple[float, ...]
    state_std: tuple[float, ...]
    action_mean: tuple[float, ...]
    action_std: tuple[float, ...]

    @classmethod
    def fit(cls, state: np.ndarray, action: np.ndarray) -> Normalization:
        def ms(x):
            return (tuple(float(v) for v in x.mean(0)),
                    tuple(float(max(v, 1e-3)) for v in x.std(0)))
        (sm, ss), (am, as_) = ms(state), ms(action)
        return cls(sm, ss, am, as_)


@dataclass
class Policy:
    """A trained network with its normalization; :meth:`act` is one control step.

    Attributes:
        net: the network (eval mode).
        norm: the normalization.
        gripper_levels: the jaw commands seen in the demonstrations (closed, open); the
            predicted width snaps to the nearer one.
        meta: the checkpoint's data set digest, training log, configs.
    """

    net: PolicyNet
    norm: Normalization
    gripper_levels: tuple[float, float]
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def cameras(self) -> tuple[str, ...]:
        return self.net.config.cameras

    @property
    def image_size(self) -> tuple[int, int]:
        return self.net.config.image_size

    def act(self, images: Mapping[str, np.ndarray], state: np.ndarray) -> np.ndarray:
        """One action (5,) float64 from images ``{camera: uint8 (H, W, 3)}`` and the state (5,).

        Raises:
            DatasetError: a camera is missing or an image has the wrong size.
        """
        w, h = self.image_size
        for c in self.cameras:
            if c not in images or np.shape(images[c]) != (h, w, 3):
                raise DatasetError(
                    f"the policy needs camera {c!r} at {w}x{h} RGB; got "
                    f"{({k: np.shape(v) for k, v in images.items()})}")
        with torch.no_grad():
            ims = {c: _to_tensor(np.asarray(images[c])[None]) for c in self.cameras}
            s = torch.as_tensor((np.asarray(state, np.float32) - self.norm.state_mean)
                                / np.asarray(self.norm.state_std, np.float32))[None]
            y = self.net(ims, s.float())[0].double().numpy()
        a = y * np.asarray(self.norm.action_std) + np.asarray(self.norm.action_mean)
        closed, opened = self.gripper_levels
        a[4] = closed if abs(a[4] - closed) < abs(a[4] - opened) else opened
        return a


def set_threads(threads: int) -> None:
    """torch's intra-op thread count (inference: 1 is fastest next to a simulator)."""
    torch.set_num_threads(max(1, int(threads)))


def _to_tensor(images: np.ndarray) -> torch.Tensor:
    """uint8 (B, H, W, 3) -> float32 (B, 3, H, W) in [0, 1]."""
    return torch.from_numpy(np.ascontiguousarray(images)).permute(0, 3, 1, 2).float() / 255.0


def _shifted(x: torch.Tensor, pad: int, gen: torch.Generator) -> torch.Tensor:
    """Random shifts of a (B, 3, H, W) batch by up to ``pad`` pixels (edge padding)."""
    if pad == 0:
        return x
    b, _, h, w = x.shape
    padded = torch.nn.functional.pad(x, (pad, pad, pad, pad), mode="replicate")
    dx = torch.randint(0, 2 * pad + 1, (b,), generator=gen)
    dy = torch.randint(0, 2 * pad + 1, (b,), generator=gen)
    rows = (torch.arange(h)[None, :] + dy[:, None])  # (B, H)
    cols = (torch.arange(w)[None, :] + dx[:, None])  # (B, W)
    idx_b = torch.arange(b)[:, None, None]
    out = padded.permute(0, 2, 3, 1)[idx_b, rows[:, :, None], cols[:, None, :]]
    return out.permute(0, 3, 1, 2)


def load_frames(root: str | Path, stride: int = 1) -> dict[str, Any]:
    """Every ``stride``-th frame of each episode of a data set: ``{"images": {camera: uint8
    (N, H, W, 3)}, "state": (N, 5), "action": (N, 5), "episode": (N,)}``."""
    info = read_info(root)
    parts: dict[str, list[np.ndarray]] = {"state": [], "action": [], "episode": []}
    ims: dict[str, list[np.ndarray]] = {c: [] for c in info.cameras}
    for cols in episodes(root):
        parts["state"].append(cols["observation.state"][::stride])
        parts["action"].append(cols["action"][::stride])
        parts["episode"].append(cols["episode_index"][::stride])
        for c in info.cameras:
            ims[c].append(cols[image_key(c)][::stride])
    out: dict[str, Any] = {k: np.concatenate(v) for k, v in parts.items()}
    out["images"] = {c: np.concatenate(v) for c, v in ims.items()}
    out["info"] = info
    return out


def train(root: str | Path, config: TrainConfig | None = None,
          model: ModelConfig | None = None,
          progress: Callable[[int, int, float], None] | None = None,
          on_epoch: Callable[[EpochLog], None] | None = None) -> TrainResult:
    """Behaviour cloning on the data set at ``root``; see the module docstring.

    Args:
        root: data set folder (:mod:`stepstl.policy.dataset`).
        config: training settings.
        model: network shape; cameras and image size default to the data set's.
        progress: called after every batch with ``(batch, batches per epoch, loss)``.
        on_epoch: called after every epoch with its :class:`EpochLog`.

    Raises:
        DatasetError: the data set is missing, empty or does not match ``model``.
    """
    cfg = config or TrainConfig()
    data = load_frames(root, cfg.frame_stride)
    info = data["info"]
    mcfg = model or ModelConfig(cameras=info.cameras, image_size=info.image_size)
    if tuple(mcfg.image_size) != tuple(info.image_size) or \
            any(c not in info.cameras for c in mcfg.cameras):
        raise DatasetError(f"the model wants cameras {list(mcfg.cameras)} at {mcfg.image_size}, "
                           f"the data set has {list(info.cameras)} at {info.image_size}")
    torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    gen = torch.Generator().manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    eps = np.unique(data["episode"])
    n_val = round(cfg.val_fraction * len(eps))
    if cfg.val_fraction > 0 and len(eps) >= 2:
        n_val = max(1, n_val)
    val_eps = eps[len(eps) - n_val:] if n_val else eps[:0]
    is_val = np.isin(data["episode"], val_eps)
    tr, va = np.flatnonzero(~is_val), np.flatnonzero(is_val)
    norm = Normalization.fit(data["state"][tr], data["action"][tr])
    s_all = ((data["state"] - np.asarray(norm.state_mean)) / np.asarray(norm.state_std)) \
        .astype(np.float32)
    a_all = ((data["action"] - np.asarray(norm.action_mean)) / np.asarray(norm.action_std)) \
        .astype(np.float32)
    grip = data["action"][:, 4]
    levels = (float(grip.min()), float(grip.max()))
    net = PolicyNet(mcfg)
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    batches = max(1, math.ceil(len(tr) / cfg.batch_size))
    total = batches * cfg.epochs
    sched = torch.optim.lr_scheduler.LambdaLR(
        opt, lambda i: 0.1 + 0.9 * 0.5 * (1 + math.cos(math.pi * min(i, total) / total)))

    def batch(idx: np.ndarray, augment: bool):
        ims = {c: _to_tensor(data["images"][c][idx]) for c in mcfg.cameras}
        if augment:
            ims = {c: _shifted(v, cfg.shift, gen) for c, v in ims.items()}
        return ims, torch.from_numpy(s_all[idx]), torch.from_numpy(a_all[idx])

    weights = torch.tensor([1.0, 1.0, 1.0, 1.0, cfg.gripper_weight])
    log: list[EpochLog] = []
    for epoch in range(cfg.epochs):
        t0 = time.perf_counter()
        net.train()
        order = rng.permutation(tr)
        losses = []
        for b in range(batches):
            ims, s, a = batch(order[b * cfg.batch_size:(b + 1) * cfg.batch_size], True)
            loss = torch.mean(weights * (net(ims, s) - a) ** 2)
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            losses.append(float(loss.detach()))
            if progress is not None:
                progress(b + 1, batches, losses[-1])
        val = _evaluate(net, va, batch, cfg.batch_size)
        entry = EpochLog(epoch + 1, float(np.mean(losses)), val, time.perf_counter() - t0)
        log.append(entry)
        if on_epoch is not None:
            on_epoch(entry)
    net.eval()
    meta = {"dataset": {"root": str(info.root), "digest": info.digest,
                        "episodes": info.episodes, "frames": info.frames,
                        "recording": info.recording},
            "train": asdict(cfg), "model": asdict(mcfg),
            "log": [asdict(e) for e in log],
            "split": {"train": [int(e) for e in eps[:len(eps) - n_val]],
                      "val": [int(e) for e in val_eps]}}
    policy = Policy(net, norm, levels, meta)
    return TrainResult(policy, tuple(log), tuple(int(e) for e in eps[:len(eps) - n_val]),
                       tuple(int(e) for e in val_eps))


def _evaluate(net: PolicyNet, idx: np.ndarray, batch, size: int) -> float:
    if len(idx) == 0:
        return float("nan")
    net.eval()
    total = 0.0
    with torch.no_grad():
        for b in range(0, len(idx), size):
            ims, s, a = batch(idx[b:b + size], False)
            total += float(torch.sum(torch.mean((net(ims, s) - a) ** 2, dim=-1)))
    return total / len(idx)


def save_checkpoint(policy: Policy, path: str | Path, *, overwrite: bool = False) -> Path:
    """Write ``policy`` (weights, configs, normalization, gripper levels, data set digest,
    training log) to ``path``.

    Raises:
        OutputExistsError: ``path`` exists and ``overwrite`` is false.
    """
    path = fresh_output(path, overwrite=overwrite)
    torch.save({"format": FORMAT, "state_dict": policy.net.state_dict(),
                "model": asdict(policy.net.config), "norm": asdict(policy.norm),
                "gripper_levels": list(policy.gripper_levels), "meta": policy.meta}, path)
    return path


def load_policy(path: str | Path) -> Policy:
    """Read a checkpoint written by :func:`save_checkpoint`.

    Raises:
        DatasetError: the file is missing or not a stepstl policy checkpoint.
    """
    path = Path(path)
    if not path.is_file():
        raise DatasetError(f"policy checkpoint {str(path)!r} does not exist; train one with: "
                           "stepstl policy train DEMOS --out policy.pt")
    try:
        ck = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 - torch raises many kinds for a foreign file
        raise DatasetError(f"{str(path)!r} is not a readable policy checkpoint ({type(exc).__name__}"
                           f"); give a file written by stepstl policy train") from None
    if not isinstance(ck, dict) or ck.get("format") != FORMAT:
        raise DatasetError(f"{str(path)!r} is not a stepstl policy checkpoint (format "
                           f"{ck.get('format') if isinstance(ck, dict) else None!r}, expected "
                           f"{FORMAT!r})")
    m = dict(ck["model"])
    mcfg = ModelConfig(cameras=tuple(m["cameras"]), image_size=tuple(m["image_size"]),
                       channels=tuple(m["channels"]), downsample=int(m["downsample"]),
                       keypoints=int(m.get("keypoints", 0)),  # none before they existed
                       hidden=int(m["hidden"]),
                       state_dim=int(m["state_dim"]), action_dim=int(m["action_dim"]))
    net = PolicyNet(mcfg)
    net.load_state_dict(ck["state_dict"])
    net.eval()
    n = ck["norm"]
    norm = Normalization(*(tuple(float(v) for v in n[k]) for k in
                           ("state_mean", "state_std", "action_mean", "action_std")))
    lv = ck["gripper_levels"]
    return Policy(net, norm, (float(lv[0]), float(lv[1])), dict(ck["meta"]))
