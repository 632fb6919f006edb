"""The behaviour-cloning network: a small ResNet per camera, spatial soft-argmax, an MLP head.

Per camera: the image average-pooled by ``downsample``, a 5x5 stride-2 stem and two residual
blocks (3x3 convolutions, the first with stride 2, group norm) turn a (3, H, W) image into C
feature maps of (H/4d, W/4d), and K 1x1 colour filters give K maps of (H/d, W/d); a spatial soft-argmax gives each map's
expected image position (x, y), 2C numbers that say *where* things are (the cube relative to the
jaws), which global average pooling would throw away. The cameras' keypoints and the normalized
proprioceptive state feed a two-layer MLP that predicts the normalized action
``[vx, vy, vz, yaw_rate, gripper_width]``.

torchvision's ``resnet18`` (11 M parameters, built for 224 px images) trains an epoch of the
default 30 demonstrations in tens of minutes on two shared CPU cores; this ResNet (about
0.1 M parameters, most of them in the head) does it in well under a minute, which is what the
10-minute training budget allows.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from stepstl.policy.dataset import DatasetError


@dataclass(frozen=True)
class ModelConfig:
    """Shape of the network.

    Attributes:
        cameras: camera names, in input order.
        image_size: ``(width, height)`` of the input images.
        channels: widths of the stem and the two residual blocks.
        downsample: the images are average-pooled by this factor first (96 px recorded, 48 px
            seen by default: the convolutions cost a quarter).
        keypoints: colour keypoints per camera (1x1 convolution + soft-argmax on the pooled
            image) beside the ResNet's.
        hidden: width of the MLP head.
        state_dim, action_dim: sizes of the state and action vectors.
    """

    cameras: tuple[str, ...] = ("front", "wrist")
    image_size: tuple[int, int] = (96, 96)
    channels: tuple[int, int, int] = (8, 16, 32)
    downsample: int = 2
    keypoints: int = 8
    hidden: int = 256
    state_dim: int = 5
    action_dim: int = 5

    def __post_init__(self) -> None:
        # 4-channel layers abort torch 2.13's CPU kernels here (a double free): 8 at least
        if not self.cameras or len(self.channels) != 3 or min(self.channels) < 8 \
                or self.hidden < 1 or self.downsample < 1 or self.keypoints < 0 \
                or min(self.image_size) < 16 * self.downsample:
            raise DatasetError(f"ModelConfig needs >= 1 camera, 3 channel widths >= 8, "
                               f"hidden >= 1 and images >= 16 px; got {self}")


class _Block(nn.Module):
    def __init__(self, cin: int, cout: int, stride: int) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(cin, cout, 3, stride=stride, padding=1, bias=False)
        self.norm1 = nn.GroupNorm(4 if cout % 4 == 0 else 1, cout)
        self.conv2 = nn.Conv2d(cout, cout, 3, padding=1, bias=False)
        self.norm2 = nn.GroupNorm(4 if cout % 4 == 0 else 1, cout)
        self.skip = nn.Conv2d(cin, cout, 1, stride=stride, bias=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = torch.relu(self.norm1(self.conv1(x)))
        return torch.relu(self.norm2(self.conv2(y)) + self.skip(x))


class _Encoder(nn.Module):
    """(B, 3, H, W) float in [0, 1] -> (B, 2C + 2K) keypoints in [-1, 1]."""

    def __init__(self, channels: tuple[int, int, int], downsample: int, keypoints: int) -> None:
        super().__init__()
        c0, c1, c2 = channels
        self.pool = nn.AvgPool2d(downsample) if downsample > 1 else nn.Identity()
        # the shortcut: K colour filters (1x1 convolutions) on the pooled image, each with its
        # soft-argmax - a yellow cube's pixel position to a fraction of a pixel, which the
        # ResNet path (three stride-2 stages later) learns only slowly
        self.fine = nn.Conv2d(3, keypoints, 1) if keypoints else None
        self.stem = nn.Sequential(nn.Conv2d(3, c0, 5, stride=2, padding=2, bias=False),
                                  nn.GroupNorm(4 if c0 % 4 == 0 else 1, c0), nn.ReLU())
        self.blocks = nn.Sequential(_Block(c0, c1, 2), _Block(c1, c2, 1))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.pool(x) - 0.5
        f = self.blocks(self.stem(x))
        if self.fine is None:
            return _soft_argmax(f)
        return torch.cat([_soft_argmax(f), _soft_argmax(self.fine(x))], dim=-1)


def _soft_argmax(f: torch.Tensor) -> torch.Tensor:
    """(B, C, H, W) feature maps -> (B, 2C) expected (x, y) of each map's softmax, in [-1, 1]."""
    b, c, h, w = f.shape
    p = torch.softmax(f.reshape(b, c, h * w), dim=-1).reshape(b, c, h, w)
    ys = torch.linspace(-1.0, 1.0, h, dtype=f.dtype)
    xs = torch.linspace(-1.0, 1.0, w, dtype=f.dtype)
    kx = (p.sum(dim=2) * xs).sum(dim=-1)
    ky = (p.sum(dim=3) * ys).sum(dim=-1)
    return torch.cat([kx, ky], dim=-1)


class PolicyNet(nn.Module):
    """Images ``{camera: (B, 3, H, W)}`` in [0, 1] and a normalized state (B, 5) -> a
    normalized action (B, 5)."""

    def __init__(self, config: ModelConfig) -> None:
        super().__init__()
        self.config = config
        self.encoders = nn.ModuleDict({c: _Encoder(config.channels, config.downsample,
                                                   config.keypoints) for c in config.cameras})
        width = 2 * (config.channels[2] + config.keypoints) * len(config.cameras) \
            + config.state_dim
        self.head = nn.Sequential(nn.Linear(width, config.hidden), nn.ReLU(),
                                  nn.Linear(config.hidden, config.hidden), nn.ReLU(),
                                  nn.Linear(config.hidden, config.action_dim))

    def forward(self, images: dict[str, torch.Tensor], state: torch.Tensor) -> torch.Tensor:
        feats = [self.encoders[c](images[c]) for c in self.config.cameras]
        return self.head(torch.cat([*feats, state], dim=-1))
