"""Offscreen camera rendering of a LIBERO scene on raw MuJoCo, independent of robosuite.

One GL context per renderer, created in the process that renders and freed explicitly
(and, for renderers still alive at interpreter exit, before MuJoCo terminates EGL, which
is what makes LIBERO print teardown exceptions).
"""

from __future__ import annotations

import atexit
import os
import weakref

import mujoco
import numpy as np
from mujoco import gl_context  # EGL / OSMesa / GLFW from MUJOCO_GL; registers its atexit first

from mugil_envs.constants import MUJOCO_CAMERAS
from mugil_envs.sim.gl import caller_context_kept, gl_error
from mugil_envs.sim.mjv_arrays import writable

__all__ = ["SceneRenderer"]

_LIVE: weakref.WeakSet[SceneRenderer] = weakref.WeakSet()
_GL_PID = os.getpid()
"""The process that initialised the GL display (at import of ``mujoco.gl_context``)."""


class SceneRenderer:
    """Renders cameras of a MuJoCo model as upright uint8 (size, size, 3) frames.

    Only visual geoms (group 1) are drawn, as robosuite does; collision geoms stay hidden.
    """

    def __init__(self, model: mujoco.MjModel, size: int, cameras: tuple[str, ...]):
        if os.getpid() != _GL_PID:
            raise RuntimeError(
                f"this process (pid {os.getpid()}) was forked from pid {_GL_PID} after that process had "
                "initialised OpenGL; a GL display cannot be inherited across fork. Create worker processes "
                "with the 'spawn' or 'forkserver' start method (e.g. gymnasium.vector.AsyncVectorEnv(..., "
                "context='spawn')), or before the parent renders anything."
            )
        self.model = model
        self.cameras = cameras
        self._camera_ids = {c: _camera_id(model, MUJOCO_CAMERAS[c]) for c in cameras}
        # the offscreen buffer is sized from the model at context creation: exactly the frame, since
        # clearing and resolving a larger (default 640x480, multisampled) buffer is most of a small frame
        saved = model.vis.global_.offwidth, model.vis.global_.offheight
        model.vis.global_.offwidth = model.vis.global_.offheight = size
        with caller_context_kept():
            try:
                self._gl = gl_context.GLContext(size, size)
                self._gl.make_current()
                self._context = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150)
            except Exception as error:  # the GL backends raise many unrelated types
                raise gl_error(error) from error
            finally:
                model.vis.global_.offwidth, model.vis.global_.offheight = saved
            mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._context)
        self._scene = mujoco.MjvScene(model, maxgeom=10_000)
        self._option = mujoco.MjvOption()
        writable(self._option.geomgroup)[0] = 0  # group 0: robosuite's collision geoms
        self._perturb = mujoco.MjvPerturb()
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._rect = mujoco.MjrRect(0, 0, size, size)
        self._pixels = np.empty((size, size, 3), np.uint8)
        _LIVE.add(self)

    def render(self, data: mujoco.MjData) -> dict[str, np.ndarray]:
        """Camera name -> upright uint8 (size, size, 3) frame of ``data``'s current state."""
        frames = {}
        with caller_context_kept():
            self._gl.make_current()
            for camera, camera_id in self._camera_ids.items():
                self._camera.fixedcamid = camera_id
                mujoco.mjv_updateScene(
                    self.model,
                    data,
                    self._option,
                    self._perturb,
                    self._camera,
                    mujoco.mjtCatBit.mjCAT_ALL,
                    self._scene,
                )
                mujoco.mjr_render(self._rect, self._scene, self._context)
                mujoco.mjr_readPixels(self._pixels, None, self._rect, self._context)
                frames[camera] = self._pixels[::-1].copy()  # OpenGL rows run bottom-up
        return frames

    def close(self) -> None:
        """Free the MuJoCo and GL contexts (idempotent)."""
        context, self._context = getattr(self, "_context", None), None
        if context is not None:
            with caller_context_kept():
                self._gl.make_current()
                context.free()
        gl, self._gl = getattr(self, "_gl", None), None
        if gl is not None:
            gl.free()
        _LIVE.discard(self)


@atexit.register
def _close_live_renderers() -> None:
    for renderer in list(_LIVE):
        renderer.close()


def _camera_id(model: mujoco.MjModel, name: str) -> int:
    camera_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, name)
    if camera_id < 0:
        raise ValueError(f"camera {name!r} is not in the scene")
    return camera_id
