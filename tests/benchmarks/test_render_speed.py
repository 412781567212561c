"""pytest-benchmark timings of one 128² agentview frame, full against fast meshes, and of env steps.

Run with ``make bench`` (benchmarks enabled); under plain ``pytest`` each runs once as a check.
The ratio table against LIBERO's own env is ``python -m benchmarks.perf.env_speed``.
"""

import gymnasium as gym
import numpy as np
import pytest

import mugil_envs  # noqa: F401

pytestmark = pytest.mark.sim


@pytest.fixture(scope="module", params=["full", "fast"])
def env(request):
    env = gym.make("MuGIL/LIBERO-10", task_id=3, render_quality=request.param)
    env.reset(seed=0, options={"init_state": 0})
    yield env
    env.close()


def test_render_frame(benchmark, env):
    scene = env.unwrapped.scene
    frame = benchmark(lambda: scene.render(("agentview",), 128)["agentview"])
    assert frame.shape == (128, 128, 3) and frame.std() > 10  # a real image, not a blank buffer


def test_env_step_with_camera(benchmark, env):
    action = np.zeros(7, np.float32)
    obs, *_ = benchmark(lambda: env.step(action))
    assert obs["agentview_rgb"].shape == (128, 128, 3)


@pytest.fixture(scope="module", params=["exact", "robosuite"])
def state_env(request):
    env = gym.make("MuGIL/LIBERO-10", task_id=3, obs_mode="state", physics=request.param)
    env.reset(seed=0, options={"init_state": 0})
    yield env
    env.close()


def test_env_step_physics_only(benchmark, state_env):
    action = np.zeros(7, np.float32)
    obs, *_ = benchmark(lambda: state_env.step(action))
    assert obs["state"].shape == (78,)


def test_chunk_step_with_camera(benchmark):
    """Ten actions open loop through ActionChunk, 128² fast frames: one frame rendered per chunk."""
    from mugil_envs.wrappers import ActionChunk

    env = gym.make("MuGIL/LIBERO-10", task_id=3, render_quality="fast", max_episode_steps=10**9)
    env = ActionChunk(env, max_actions=10)
    try:
        env.reset(seed=0, options={"init_state": 0})
        chunk = np.zeros((10, 7), np.float32)
        before, calls = env.unwrapped.frames_rendered, []

        def step():
            calls.append(1)
            return env.step(chunk)

        obs, *_, info = benchmark(step)
        assert len(info["chunk_infos"]) == 10 and obs["agentview_rgb"].std() > 10
        assert env.unwrapped.frames_rendered - before == len(calls)  # one frame per chunk of ten steps
    finally:
        env.close()
