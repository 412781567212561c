"""``import mugil_envs`` registers one id per suite, lazily and with string entry points."""

import gymnasium as gym
import pytest

import mugil_envs
from mugil_envs.tasks.suites import SUITE_MAX_STEPS


def test_ids_are_registered_with_string_entry_points():
    assert mugil_envs.ENV_IDS == (
        "MuGIL/LIBERO-Goal",
        "MuGIL/LIBERO-Object",
        "MuGIL/LIBERO-Spatial",
        "MuGIL/LIBERO-10",
        "MuGIL/LIBERO-90",
    )
    for env_id in mugil_envs.ENV_IDS:
        spec = gym.spec(env_id)
        assert spec.entry_point == "mugil_envs.env:LiberoEnv"
        assert spec.max_episode_steps == SUITE_MAX_STEPS[spec.kwargs["suite"]]
        spec.to_json()  # serialisable: no callables


def test_make_builds_no_simulator_until_reset():
    env = gym.make("MuGIL/LIBERO-10", task_id=3)
    assert env.unwrapped.scene is None
    assert env.unwrapped.task.index == 3
    assert env.observation_space["agentview_rgb"].shape == (128, 128, 3)
    env.close()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"obs_mode": "depth"}, r"obs_mode must be one of \['rgb', 'state', 'rgb\+state'\], got 'depth'"),
        ({"cameras": ("frontview",)}, "camera must be one of"),
        ({"camera_size": 0}, "camera_size must be a positive int, got 0"),
        ({"image_flip": "rot90"}, "image_flip must be one of"),
        ({"task_id": 12}, r"task_id must be an int in \[0, 10\)"),
        ({"settle_steps": -1}, "settle_steps must be a non-negative int"),
    ],
)
def test_bad_constructor_arguments_are_clear_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        gym.make("MuGIL/LIBERO-Goal", **kwargs)
