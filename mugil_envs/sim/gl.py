"""Headless OpenGL set-up for MuJoCo rendering, with an actionable error when none works."""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["GL_BACKENDS", "GLBackendError", "caller_context_kept", "configure_headless_gl", "gl_error", "is_gl_failure"]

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


@contextmanager
def caller_context_kept() -> Iterator[None]:
    """Make the GL context that was current before the block current again after it (EGL).

    Our renderers make their own context current to draw. robosuite's renderer does not make its
    context current before each frame: it draws into whatever context is current. Without this,
    a LIBERO env rendering after one of ours would draw into our context (another buffer size, so
    another image). When no context was current before, ours is released. OSMesa and GLX keep
    their current context per thread the same way but are not handled here.
    """
    if os.environ.get("MUJOCO_GL", "egl").lower() != "egl":
        yield
        return
    from OpenGL import EGL

    display, context = EGL.eglGetCurrentDisplay(), EGL.eglGetCurrentContext()
    draw, read = EGL.eglGetCurrentSurface(EGL.EGL_DRAW), EGL.eglGetCurrentSurface(EGL.EGL_READ)
    try:
        yield
    finally:
        if context:
            EGL.eglMakeCurrent(display, draw, read, context)
        else:
            from mujoco.egl import EGL_DISPLAY

            EGL.eglMakeCurrent(EGL_DISPLAY, EGL.EGL_NO_SURFACE, EGL.EGL_NO_SURFACE, EGL.EGL_NO_CONTEXT)
