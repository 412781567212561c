"""Headless OpenGL set-up for MuJoCo rendering, with an actionable error when none works."""

from __future__ import annotations

import os

__all__ = ["GL_BACKENDS", "GLBackendError", "configure_headless_gl", "gl_error", "is_gl_failure"]

GL_BACKENDS = ("egl", "osmesa", "glx")
"""Values of ``MUJOCO_GL`` that render without a window on Linux."""

_HINT = (
    "MuJoCo could not create an OpenGL context with MUJOCO_GL={backend!r}: {error}\n"
    "Set MUJOCO_GL to a working headless backend before starting Python:\n"
    "  MUJOCO_GL=egl     GPU or Mesa EGL      (Debian: apt-get install libegl1 libgl1-mesa-dri)\n"
    "  MUJOCO_GL=osmesa  pure-CPU OSMesa      (Debian: apt-get install libosmesa6)\n"
    "obs_mode='state' renders nothing, but MuJoCo still loads the backend MUJOCO_GL names at import."
)
_GL_WORDS = ("MUJOCO_GL", "EGL", "OSMesa", "OpenGL", "GLFW", "gladLoadGL", "display")


class GLBackendError(RuntimeError):
    """No OpenGL backend could create a rendering context."""


def configure_headless_gl() -> str:
    """Default ``MUJOCO_GL`` (and PyOpenGL's platform) to EGL when unset; return the backend.

    Must run before ``mujoco``'s GL module or robosuite is imported, which this package's
    ``env`` module guarantees.
    """
    backend = os.environ.setdefault("MUJOCO_GL", "egl").lower()
    if backend in ("egl", "osmesa"):
        os.environ.setdefault("PYOPENGL_PLATFORM", backend)
    return backend


def is_gl_failure(error: BaseException) -> bool:
    """Whether ``error`` (raised while importing or starting MuJoCo) is about the GL backend."""
    return any(word.lower() in str(error).lower() for word in _GL_WORDS)


def gl_error(error: BaseException) -> GLBackendError:
    """Wrap a context-creation failure into a :class:`GLBackendError` that names the fixes."""
    backend = os.environ.get("MUJOCO_GL", "<unset>")
    return GLBackendError(_HINT.format(backend=backend, error=f"{type(error).__name__}: {error}"))
