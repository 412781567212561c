"""Writes into the visualisation structs' small arrays that land where they are meant to (google-deepmind/mujoco#1808).

mujoco 2.3.7's Python bindings, under numpy 2, return the small fixed-size arrays of some structs as
views with stride 0: ``MjvOption.geomgroup`` and ``flags``, ``MjvScene.flags``, ``MjvCamera.lookat``
and others. Every ``a[k] = v`` then writes element 0. robosuite hides its collision geoms with
``vopt.geomgroup[0] = 0; vopt.geomgroup[1] = 1``, so under numpy 2 the second write turns group 0 back
on and LIBERO's own ``OffScreenRenderEnv`` draws the collision geoms over the robot: a green arm and a
blue gripper, where LIBERO's datasets (numpy 1.22) show the white Panda. Physics is untouched: nothing
that steps the simulation writes such an array.

:func:`writable` is the one way this project writes these arrays: a view with the array's true,
contiguous strides. :func:`guard_robosuite` makes robosuite's own write go through it; importing
:mod:`mugil_envs.sim.scene` installs it, so a LIBERO env built in a process that runs a MuGIL env draws
the white Panda too. Call it yourself before building LIBERO's env in a process that has not.
:func:`check` runs at that import: it fails, naming the bug, if a write through :func:`writable` does not
land.
"""

from __future__ import annotations

import mujoco
import numpy as np

__all__ = ["BUG", "check", "guard_robosuite", "has_stride_bug", "show_geom_groups", "writable"]

BUG = "google-deepmind/mujoco#1808 (stride-0 views of small struct arrays in mujoco<3.1 under numpy 2)"


def has_stride_bug() -> bool:
    """Whether this mujoco and numpy return ``MjvOption.geomgroup`` with stride 0."""
    return 0 in mujoco.MjvOption().geomgroup.strides


def writable(array: np.ndarray) -> np.ndarray:
    """``array`` itself, or, when a binding handed out a stride-0 view, a view of its memory with true strides."""
    if array.ndim == 0 or 0 not in array.strides or array.size <= 1:
        return array
    strides = np.empty(array.shape, array.dtype).strides  # the struct's arrays are C-contiguous
    return np.lib.stride_tricks.as_strided(array, shape=array.shape, strides=strides)


def guard_robosuite() -> None:
    """Make robosuite's geom-group write (``MujocoEnv._reset_internal``) land through :func:`writable`; idempotent."""
    from robosuite.environments.base import MujocoEnv

    reset_internal = MujocoEnv._reset_internal
    if getattr(reset_internal, "mugil_guarded", False):
        return

    def _reset_internal(self) -> None:
        reset_internal(self)
        show_geom_groups(self)  # what robosuite writes, written where it means it

    _reset_internal.mugil_guarded = True
    _reset_internal.__doc__ = reset_internal.__doc__
    MujocoEnv._reset_internal = _reset_internal


def show_geom_groups(env, collision: bool | None = None, visual: bool | None = None) -> None:
    """Draw robosuite ``env``'s collision (group 0) and visual (group 1) geoms in its offscreen renderer, or not.

    ``None`` keeps the env's ``render_collision_mesh`` / ``render_visual_mesh``; a value sets it, so that the
    guarded reset (hard resets rebuild the renderer) keeps it.
    """
    if collision is not None:
        env.render_collision_mesh = collision
    if visual is not None:
        env.render_visual_mesh = visual
    context = getattr(env.sim, "_render_context_offscreen", None) if env.has_offscreen_renderer else None
    if context is not None:
        groups = writable(context.vopt.geomgroup)
        groups[0] = 1 if env.render_collision_mesh else 0
        groups[1] = 1 if env.render_visual_mesh else 0


def check() -> None:
    """Raise, naming the bug, if a write through :func:`writable` does not land where it is meant to."""
    option = mujoco.MjvOption()
    wanted = np.array([0, 1, 1, 0, 0, 0], np.uint8)
    writable(option.geomgroup)[:] = wanted
    if not np.array_equal(writable(option.geomgroup), wanted):
        raise RuntimeError(
            f"MjvOption.geomgroup writes do not land (strides {option.geomgroup.strides}; mujoco "
            f"{mujoco.__version__}, numpy {np.__version__}): {BUG}; mugil_envs.sim.mjv_arrays.writable needs updating"
        )
