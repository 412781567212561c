"""Our renderer leaves the caller's GL context current: a LIBERO env's frames are unchanged around our renders.

robosuite's renderer draws into whatever GL context is current, without making its own current before
each frame, so a renderer that leaves its context current changes LIBERO's images.
"""

import os

import numpy as np
import pytest

pytestmark = [pytest.mark.sim, pytest.mark.skipif(os.environ.get("MUJOCO_GL", "egl") != "egl", reason="EGL only")]


def test_a_libero_env_renders_the_same_frame_before_and_after_ours():
    import gymnasium as gym
    from libero.libero import get_libero_path
    from libero.libero.envs.env_wrapper import OffScreenRenderEnv

    import mugil_envs  # noqa: F401
    from mugil_envs.tasks.suites import get_task

    task = get_task("LIBERO-Object", 0)
    libero = OffScreenRenderEnv(
        bddl_file_name=os.path.join(get_libero_path("bddl_files"), task.bddl_file),
        camera_heights=128,
        camera_widths=128,
    )
    ours = gym.make("MuGIL/LIBERO-Object", task_id=0, camera_size=64, render_quality="fast")
    try:
        libero.reset()
        sim = libero.env.sim

        def frame():
            return np.asarray(sim.render(camera_name="agentview", width=128, height=128))

        before = frame()
        obs, _ = ours.reset(seed=0, options={"init_state": 0})  # creates our context and renders with it
        assert obs["agentview_rgb"].std() > 10
        after = frame()
        ours.step(np.zeros(7, np.float32))  # renders again
        again = frame()
        assert before.std() > 10 and np.array_equal(before, after) and np.array_equal(before, again)
    finally:
        ours.close()
        libero.close()
