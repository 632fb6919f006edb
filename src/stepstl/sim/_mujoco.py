"""The one place stepstl imports mujoco, after choosing a headless OpenGL backend.

``MUJOCO_GL`` must be set before mujoco is imported. A value the user set is respected;
otherwise EGL is used when ``libEGL`` can be found (Mesa llvmpipe renders on the CPU), else
OSMesa when ``libOSMesa`` can be found (Debian package ``libosmesa6``).
"""

from __future__ import annotations

import ctypes.util
import logging
import os

from stepstl.errors import require_package

log = logging.getLogger(__name__)


def choose_gl_backend() -> str:
    """Set ``MUJOCO_GL`` if unset and return the backend in effect."""
    current = os.environ.get("MUJOCO_GL")
    if current:
        return current
    if ctypes.util.find_library("EGL"):
        backend = "egl"
    elif ctypes.util.find_library("OSMesa"):
        backend = "osmesa"
    else:
        backend = "egl"  # rendering will fail with a SimError naming both options
    os.environ["MUJOCO_GL"] = backend
    if backend == "egl" and not os.environ.get("PYOPENGL_PLATFORM"):
        os.environ["PYOPENGL_PLATFORM"] = "egl"
    log.debug("MUJOCO_GL=%s", backend)
    return backend


choose_gl_backend()
mujoco = require_package("mujoco", extra="sim", purpose="the MuJoCo tabletop simulation")
