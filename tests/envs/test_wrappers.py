"""``ActionChunk``: chunks stepped open loop, frames rendered only for the observation returned."""

import gymnasium as gym
import numpy as np
import pytest

import mugil_envs  # noqa: F401
from mugil_envs.constants import OBS_AGENTVIEW
from mugil_envs.wrappers import ActionChunk

pytestmark = pytest.mark.sim

KW = {"task_id": 0, "obs_mode": "rgb", "camera_size": 32, "render_quality": "fast"}
OPTIONS = {"init_state": 0}


def _actions(n):
    return np.random.default_rng(1).uniform(-1, 1, (n, 7)).astype(np.float32)


def test_chunks_return_what_single_steps_return_and_render_once_per_chunk():
    actions = _actions(12)
    single = gym.make("MuGIL/LIBERO-Object", **KW)
    chunked = ActionChunk(gym.make("MuGIL/LIBERO-Object", **KW), max_actions=5)
    try:
        single.reset(seed=0, options=OPTIONS)
        chunked.reset(seed=0, options=OPTIONS)
        per_step = [single.step(a) for a in actions]
        ends = [5, 10, 12]
        for start, end in zip([0, 5, 10], ends, strict=True):
            obs, reward, terminated, truncated, info = chunked.step(actions[start:end])
            want_obs, *_, want_info = per_step[end - 1]
            assert np.array_equal(obs[OBS_AGENTVIEW], want_obs[OBS_AGENTVIEW]) and obs[OBS_AGENTVIEW].any()
            assert np.array_equal(obs["proprio"], want_obs["proprio"])
            assert [i["stage"] for i in info["chunk_infos"]] == [per_step[t][4]["stage"] for t in range(start, end)]
            assert info["stages_reached"] == want_info["stages_reached"] and not (terminated or truncated)
        assert single.unwrapped.frames_rendered == 1 + 12  # reset, then every step
        assert chunked.unwrapped.frames_rendered == 1 + len(ends)  # reset, then the last step of each chunk
        assert chunked.unwrapped.render_frames  # restored
    finally:
        single.close()
        chunked.close()


def test_a_chunk_cut_by_the_time_limit_returns_that_steps_observation():
    actions = _actions(10)
    single = gym.make("MuGIL/LIBERO-Object", max_episode_steps=7, **KW)
    chunked = ActionChunk(gym.make("MuGIL/LIBERO-Object", max_episode_steps=7, **KW), max_actions=5)
    try:
        single.reset(seed=0, options=OPTIONS)
        chunked.reset(seed=0, options=OPTIONS)
        for a in actions[:7]:
            want_obs, *_ = single.step(a)
        chunked.step(actions[:5])
        obs, _, terminated, truncated, info = chunked.step(actions[5:10])
        assert truncated and not terminated and len(info["chunk_infos"]) == 2
        assert np.array_equal(obs[OBS_AGENTVIEW], want_obs[OBS_AGENTVIEW])
    finally:
        single.close()
        chunked.close()


def test_bad_chunks_and_envs_are_refused():
    env = ActionChunk(gym.make("MuGIL/LIBERO-Object", **KW), max_actions=3)
    try:
        env.reset(seed=0, options=OPTIONS)
        with pytest.raises(ValueError, match=r"shape \(n, 7\) with 1 <= n <= 3, got \(4, 7\)"):
            env.step(np.zeros((4, 7)))
        with pytest.raises(ValueError, match=r"got \(7,\)"):
            env.step(np.zeros(7))
    finally:
        env.close()
    with pytest.raises(ValueError, match="max_actions must be an int >= 1"):
        ActionChunk(gym.make("MuGIL/LIBERO-Object", **KW), max_actions=0)
    with pytest.raises(TypeError, match="needs a MuGIL env"):
        ActionChunk(gym.make("CartPole-v1"), max_actions=2)
