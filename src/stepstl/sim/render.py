"""Offscreen RGB, depth and segmentation rendering, with camera intrinsics and extrinsics.

Camera conventions returned here are OpenCV's: intrinsics ``K`` (3, 3) map camera-frame
points (x right, y down, z forward) to pixels ``(u, v)`` where ``u`` is the column and ``v``
the row, pixel centres at integer + 0.5; extrinsics are the camera-to-world transform (4, 4).
"""

from __future__ import annotations

import atexit
import math
import weakref

import numpy as np

from stepstl.errors import SimError, one_of
from stepstl.sim._mujoco import mujoco

# Renderers still open at interpreter exit are closed while the GL libraries are alive
# (PyOpenGL's OSMesa teardown fails noisily once module globals are gone).
_OPEN: weakref.WeakSet = weakref.WeakSet()


@atexit.register
def _close_all() -> None:
    for r in list(_OPEN):
        r.close()


#: Segmentation value for pixels that show the robot.
SEG_ROBOT = -2
#: Segmentation value for pixels that show the table, floor or nothing.
SEG_BACKGROUND = -1


class CameraRenderer:
    """Renders a model's named cameras at one size.

    Args:
        model: the ``mujoco.MjModel``.
        width: image width in pixels.
        height: image height in pixels.
        geom_object: per geom, the object index or -1 (see ``ModelIndex.geom_object``).
        robot_geoms: geom ids of the robot (labelled :data:`SEG_ROBOT`).
        shadows: render shadows (about 3x slower on a CPU rasterizer; on for videos, off for
            observation images by default). Reflections are always off.

    Raises:
        SimError: no OpenGL context could be created (names the ``MUJOCO_GL`` options).
    """

    def __init__(self, model, width: int, height: int, geom_object: tuple[int, ...] = (),
                 robot_geoms: frozenset[int] = frozenset(), shadows: bool = False) -> None:
        if width > model.vis.global_.offwidth or height > model.vis.global_.offheight:
            model.vis.global_.offwidth = max(width, model.vis.global_.offwidth)
            model.vis.global_.offheight = max(height, model.vis.global_.offheight)
        self.model = model
        self.width, self.height = int(width), int(height)
        try:
            self._renderer = mujoco.Renderer(model, height=self.height, width=self.width)
        except Exception as exc:  # the GL backends raise assorted types
            import os

            raise SimError(
                f"could not create an offscreen OpenGL context with MUJOCO_GL="
                f"{os.environ.get('MUJOCO_GL')!r} ({exc}); set MUJOCO_GL=egl (needs libEGL, e.g. "
                f"Mesa) or MUJOCO_GL=osmesa (apt-get install libosmesa6)"
            ) from exc
        lut = np.full(model.ngeom + 1, SEG_BACKGROUND, dtype=np.int32)
        for g, o in enumerate(geom_object):
            lut[g] = o
        for g in robot_geoms:
            lut[g] = SEG_ROBOT
        self._seg_lut = lut  # index ngeom maps the "no geom" value -1
        self._mode = "rgb"
        self.shadows = bool(shadows)
        self._closed = False
        _OPEN.add(self)

    def _update(self, data, camera: str) -> None:
        r = self._renderer
        r.update_scene(data, self.camera_id(camera))
        r.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = self.shadows
        r.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False

    def camera_id(self, camera: str) -> int:
        """Id of the named camera, raising :class:`SimError` that lists the cameras."""
        cid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        if cid < 0:
            names = [mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_CAMERA, i)
                     for i in range(self.model.ncam)]
            raise SimError(f"unknown camera {camera!r}; the model has {one_of(names)}")
        return cid

    def _set_mode(self, mode: str) -> None:
        if mode == self._mode:
            return
        r = self._renderer
        r.disable_depth_rendering()
        r.disable_segmentation_rendering()
        if mode == "depth":
            r.enable_depth_rendering()
        elif mode == "seg":
            r.enable_segmentation_rendering()
        self._mode = mode

    def rgb(self, data, camera: str) -> np.ndarray:
        """RGB image, shape (H, W, 3), uint8."""
        self._set_mode("rgb")
        self._update(data, camera)
        return self._renderer.render().copy()

    def depth(self, data, camera: str) -> np.ndarray:
        """Planar depth (distance along the optical axis, m), shape (H, W), float32.

        Pixels where no surface was hit (the far clipping plane) are ``inf``.
        """
        self._set_mode("depth")
        self._update(data, camera)
        depth = self._renderer.render().astype(np.float32)
        far = float(self.model.vis.map.zfar * self.model.stat.extent)
        depth[depth >= 0.999 * far] = np.inf
        return depth

    def segmentation(self, data, camera: str) -> np.ndarray:
        """Per-pixel object index (>= 0), :data:`SEG_ROBOT` or :data:`SEG_BACKGROUND`.

        Returns:
            Shape (H, W), int32.
        """
        self._set_mode("seg")
        self._update(data, camera)
        raw = self._renderer.render()
        ids, types = raw[..., 0], raw[..., 1]
        is_geom = (types == int(mujoco.mjtObj.mjOBJ_GEOM)) & (ids >= 0)
        geom = np.where(is_geom, ids, self.model.ngeom)
        return self._seg_lut[geom]

    def intrinsics(self, camera: str) -> np.ndarray:
        """Pinhole intrinsics ``K`` for this image size, shape (3, 3)."""
        fovy = math.radians(float(self.model.cam_fovy[self.camera_id(camera)]))
        f = 0.5 * self.height / math.tan(0.5 * fovy)
        return np.array([[f, 0.0, 0.5 * self.width], [0.0, f, 0.5 * self.height], [0.0, 0.0, 1.0]])

    def extrinsics(self, data, camera: str) -> np.ndarray:
        """Camera-to-world transform in the OpenCV camera convention, shape (4, 4)."""
        cid = self.camera_id(camera)
        t = np.eye(4)
        # MuJoCo cameras look along -z with +y up; OpenCV looks along +z with +y down.
        t[:3, :3] = data.cam_xmat[cid].reshape(3, 3) @ np.diag([1.0, -1.0, -1.0])
        t[:3, 3] = data.cam_xpos[cid]
        return t

    def close(self) -> None:
        """Release the GL context (idempotent)."""
        if not self._closed:
            self._closed = True
            _OPEN.discard(self)
            self._renderer.close()
