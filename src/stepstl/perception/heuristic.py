"""A labeler that looks: colour and shape measured on the image and the depth points.

:class:`HeuristicLabeler` stands in for a VLM labeler where none is available (tests, offline
runs): it names a mask's colour from its RGB pixels (:func:`stepstl.perception.color_name`)
and its category from the geometry of its back-projected points, never from the simulator:

==========  ==========================================================================
height      top of the points above the table
size        largest half-extent of the top surface along its own axes
round       the top surface leaves the corners of its bounding box empty (a rim or a
            disc), unlike a square face or a rectangular rim
==========  ==========================================================================

then: flat (under ``flat`` m) is a stove; a large footprint is a plate (low and round), a
bowl (round), a tray (low, rectangular) or a chest; a small one is an obstacle (tall), a mug
(round and taller than a cube) or a cube. White and grey differ only in brightness, so from
the oblique front camera a white object's darker faces can read grey (see
:func:`~stepstl.perception.color_name`). The thresholds fit the tabletop kinds (:mod:`stepstl.sim.objects`); other
objects get the nearest of these categories, which is what a heuristic can do.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from stepstl.perception.camera import RGBDFrame, backproject
from stepstl.perception.estimate import _box_yaw, top_height
from stepstl.perception.interfaces import InstanceMask, MaskLabel, color_name
from stepstl.world import Label


@dataclass(frozen=True)
class ShapeCues:
    """What :class:`HeuristicLabeler` measured on one mask (metres)."""

    height: float
    size: float
    corner_fill: float


class HeuristicLabeler:
    """Category from the points' shape, colour from the pixels (see the module docstring).

    Args:
        table_height: z of the table top (m).
        min_points: masks with fewer valid depth points are dropped.
        flat: objects lower than this are flat (a stove) (m).
        large: a top surface with a half-extent above this is large (m).
        tall: small objects taller than this are obstacles (m).
        low: large round objects lower than this are plates; large rectangular ones trays (m).
        mug: small round objects at least this tall are mugs, lower ones cubes whose top face
            was seen too thin to show its corners (m).
        corner_fill: a top surface with fewer of its points in its bounding box's corners
            than this fraction is round.
    """

    def __init__(self, *, table_height: float = 0.0, min_points: int = 20, flat: float = 0.006,
                 large: float = 0.05, tall: float = 0.15, low: float = 0.035,
                 mug: float = 0.065, corner_fill: float = 0.02) -> None:
        self.table_height = float(table_height)
        self.min_points = int(min_points)
        self.flat, self.large, self.tall, self.low = float(flat), float(large), float(tall), float(low)
        self.mug = float(mug)
        self.corner_fill = float(corner_fill)

    def cues(self, frame: RGBDFrame, instance: InstanceMask) -> ShapeCues | None:
        """The measured cues of ``instance``, or None with too few depth points."""
        pts = backproject(frame, instance.mask)
        if len(pts) < self.min_points:
            return None
        z_top = top_height(pts)
        top = pts[pts[:, 2] >= z_top - 0.006][:, :2]
        top = top - 0.5 * (top.min(axis=0) + top.max(axis=0))
        spread = np.linalg.eigvalsh(np.cov(top.T)) if len(top) >= 3 else np.ones(2)
        square = math.sqrt(max(spread[1], 1e-12) / max(spread[0], 1e-12)) <= 1.15
        yaw = _box_yaw(top - top.mean(axis=0), 1.0, 1.0 if square else 0.5)
        c, s = math.cos(yaw), math.sin(yaw)
        local = top @ np.array([[c, -s], [s, c]])
        lo, hi = local.min(axis=0), local.max(axis=0)
        half = np.maximum(0.5 * (hi - lo), 1e-6)
        uv = (local - 0.5 * (lo + hi)) / half
        corners = float(np.mean((np.abs(uv[:, 0]) > 0.75) & (np.abs(uv[:, 1]) > 0.75)))
        return ShapeCues(height=z_top - self.table_height, size=float(half.max()),
                         corner_fill=corners)

    def category(self, cues: ShapeCues) -> str:
        """The category the cues fit best."""
        round_ = cues.corner_fill < self.corner_fill
        if cues.height < self.flat:
            return "stove"
        if cues.size > self.large:
            if round_:
                return "plate" if cues.height < 0.5 * self.low else "bowl"
            return "tray" if cues.height < self.low else "chest"
        if cues.height > self.tall:
            return "obstacle"
        return "mug" if round_ and cues.height >= self.mug else "cube"

    def label(self, frame: RGBDFrame, instance: InstanceMask) -> MaskLabel | None:
        """The label of ``instance`` from its pixels and points; None with too few points."""
        cues = self.cues(frame, instance)
        if cues is None:
            return None
        return MaskLabel.from_label(Label(self.category(cues),
                                          color_name(frame.rgb, instance.mask)))
