"""The env contract on the real LIBERO simulator."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import mugil_envs
from mugil_envs.constants import OBS_AGENTVIEW, OBS_PROPRIO, OBS_STATE

pytestmark = pytest.mark.sim


@pytest.mark.parametrize("env_id", mugil_envs.ENV_IDS)
def test_gymnasium_and_sb3_checkers_pass(env_id):
    env = gym.make(env_id, task_id=0, obs_mode="rgb+state")
    try:
        check_env(env.unwrapped, skip_render_check=True)
        sb3_check_env(env.unwrapped, warn=False)
        obs, info = env.reset(seed=1)
        assert set(obs) == {OBS_AGENTVIEW, OBS_PROPRIO, OBS_STATE}
        assert {"task_id", "task_name", "suite", "init_state", "language", "is_success"} <= set(info)
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs) and reward == 0.0 and not terminated
    finally:
        env.close()


def _rollout(env, seed, options, steps=20):
    obs, info = env.reset(seed=seed, options=options)
    frames, states = [obs[OBS_AGENTVIEW]], [obs[OBS_STATE]]
    env.action_space.seed(seed)
    for _ in range(steps):
        obs, *_ = env.step(env.action_space.sample())
        frames.append(obs[OBS_AGENTVIEW])
        states.append(obs[OBS_STATE])
    return info, np.stack(frames), np.stack(states)


def test_same_seed_and_options_give_identical_episodes():
    env = gym.make("MuGIL/LIBERO-Goal", obs_mode="rgb+state")
    other = gym.make("MuGIL/LIBERO-Goal", obs_mode="rgb+state")
    try:
        info, frames, states = _rollout(env, 7, {"task_id": 2, "init_state": 4})
        _, frames_again, states_again = _rollout(env, 7, {"task_id": 2, "init_state": 4})
        _, frames_other, states_other = _rollout(other, 7, {"task_id": 2, "init_state": 4})
        assert (info["task_id"], info["init_state"]) == (2, 4)
        np.testing.assert_array_equal(states, states_again)
        np.testing.assert_array_equal(frames, frames_again)
        np.testing.assert_array_equal(states, states_other)
    finally:
        env.close()
        other.close()


def test_fixture_placement_follows_the_seed_not_the_global_rng():
    env = gym.make("MuGIL/LIBERO-Goal", obs_mode="state", task_id=0)

    def cabinet_position(seed):
        env.reset(seed=seed, options={"init_state": 0})
        scene = env.unwrapped.scene
        return scene.sim.data.body_xpos[scene.base.obj_body_id["wooden_cabinet_1"]].copy()

    try:
        first = cabinet_position(0)
        np.random.seed(123)  # the process-global RNG LIBERO draws from must not matter
        global_before = np.random.get_state()[1].copy()
        np.testing.assert_array_equal(first, cabinet_position(0))
        np.testing.assert_array_equal(global_before, np.random.get_state()[1])  # and is left untouched
        assert not np.allclose(first, cabinet_position(1))
    finally:
        env.close()


def test_reset_without_options_draws_task_and_init_state_from_seed():
    env = gym.make("MuGIL/LIBERO-Object", obs_mode="state")
    try:
        _, first = env.reset(seed=3)
        _, again = env.reset(seed=3)
        assert (first["task_id"], first["init_state"]) == (again["task_id"], again["init_state"])
        drawn = {tuple(env.reset(seed=s)[1][k] for k in ("task_id", "init_state")) for s in range(4)}
        assert len(drawn) > 1
    finally:
        env.close()


@pytest.fixture(scope="module")
def goal_env():
    env = gym.make("MuGIL/LIBERO-Goal", obs_mode="state")
    env.reset(seed=0, options={"task_id": 0, "init_state": 0})
    yield env
    env.close()


@pytest.mark.parametrize(
    ("action", "match"),
    [
        (np.zeros(6), r"action must have shape \(7,\), got shape \(6,\)"),
        (np.zeros((1, 7)), r"got shape \(1, 7\)"),
        (np.full(7, np.nan), "action must be finite"),
        (np.array([0, 0, 0, 0, 0, np.inf, 0]), "action must be finite"),
        (np.array(["a"] * 7), "action must be a real-valued float or int array, got dtype <U1"),
        (np.zeros(7, dtype=bool), "got dtype bool"),
    ],
)
def test_bad_actions_raise(goal_env, action, match):
    with pytest.raises(ValueError, match=match):
        goal_env.step(action)


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"task_id": 10}, r"task_id must be an int in \[0, 10\) for LIBERO-Goal, got 10"),
        ({"init_state": 50}, r"init_state must be an int in \[0, 50\) for LIBERO-Goal task 0 \(or 'sampled'\), got 50"),
        ({"init_state": "3"}, r"got '3'"),
        ({"task": 1}, r"unknown reset options \['task'\]"),
    ],
)
def test_bad_reset_options_raise(goal_env, options, match):
    with pytest.raises(ValueError, match=match):
        goal_env.reset(seed=0, options={"task_id": 0, **options})


def test_out_of_range_actions_are_clipped_like_robosuite(goal_env):
    goal_env.reset(seed=0, options={"task_id": 0, "init_state": 0})
    big, *_ = goal_env.step(np.array([5.0, 0, 0, 0, 0, 0, -1]))
    goal_env.reset(seed=0, options={"task_id": 0, "init_state": 0})
    one, *_ = goal_env.step(np.array([1.0, 0, 0, 0, 0, 0, -1]))
    np.testing.assert_array_equal(big[OBS_PROPRIO], one[OBS_PROPRIO])


def test_async_vector_env_steps_in_worker_processes():
    # spawn: this test process has rendered already, and a GL display cannot cross a fork.
    envs = gym.make_vec(
        "MuGIL/LIBERO-Spatial",
        num_envs=2,
        vectorization_mode="async",
        vector_kwargs={"context": "spawn"},
        obs_mode="rgb",
        task_id=1,
    )
    try:
        obs, infos = envs.reset(seed=[0, 1])
        assert obs[OBS_AGENTVIEW].shape == (2, 128, 128, 3)
        for _ in range(2):
            obs, rewards, terminated, truncated, infos = envs.step(envs.action_space.sample())
        assert rewards.shape == (2,) and list(infos["task_id"]) == [1, 1]
    finally:
        envs.close()


def test_image_flip_matches_official_orientation():
    upright = gym.make("MuGIL/LIBERO-Goal", task_id=0)
    flipped = gym.make("MuGIL/LIBERO-Goal", task_id=0, image_flip="vertical")
    try:
        a = upright.reset(seed=0, options={"init_state": 0})[0][OBS_AGENTVIEW]
        b = flipped.reset(seed=0, options={"init_state": 0})[0][OBS_AGENTVIEW]
        np.testing.assert_array_equal(a[::-1], b)
        assert not np.array_equal(a, b)
    finally:
        upright.close()
        flipped.close()


def test_a_vector_env_with_its_own_task_and_init_state_per_sub_env():
    """One env function per sub-env sets its task; ``reset_mask`` resets one sub-env with its own init state."""
    from functools import partial

    envs = gym.vector.SyncVectorEnv(
        [partial(gym.make, "MuGIL/LIBERO-Object", task_id=k, obs_mode="state") for k in (0, 1)]
    )
    try:
        _, infos = envs.reset(seed=[0, 1], options={"init_state": 2})  # options go to every sub-env
        assert list(infos["task_id"]) == [0, 1] and list(infos["init_state"]) == [2, 2]
        _, infos = envs.reset(options={"init_state": 7, "reset_mask": np.array([False, True])})
        assert infos["init_state"][1] == 7
        with pytest.raises(ValueError, match="task_id"):
            envs.reset(options={"task_id": [0, 1]})  # a list is not split over the sub-envs
    finally:
        envs.close()
