"""Soft resets (model kept) give exactly the episodes of LIBERO's hard resets (model rebuilt)."""

import numpy as np
import pytest

from mugil_envs.tasks.suites import get_task

pytestmark = pytest.mark.sim


def _episodes(scene, actions):
    states = []
    for episode, init_state in enumerate((0, 3, 0)):
        scene.reset(init_state, placement_seed=100 + episode)
        for action in actions:
            scene.step(action)
            states.append(scene.sim.get_state().flatten())
    return np.stack(states)


@pytest.mark.parametrize(("suite", "task_id"), [("LIBERO-10", 3), ("LIBERO-Goal", 7)])
def test_soft_reset_episodes_equal_hard_reset_episodes(suite, task_id):
    from mugil_envs.sim.scene import LiberoScene

    actions = np.random.default_rng(0).uniform(-1, 1, (15, 7))
    hard, soft = LiberoScene(get_task(suite, task_id), hard_reset=True), LiberoScene(get_task(suite, task_id))
    try:
        np.testing.assert_array_equal(_episodes(hard, actions), _episodes(soft, actions))
    finally:
        hard.close()
        soft.close()


def test_sampled_scenes_follow_the_seed_and_vary_like_libero_init_states():
    """``init_state="sampled"``: the seed decides the scene; objects and arm joints vary as in the fixed states."""
    import gymnasium as gym

    from mugil_envs.sim.scene import ROBOT_INIT_NOISE

    env = gym.make("MuGIL/LIBERO-Goal", task_id=7, obs_mode="state")
    try:
        scenes = []
        for seed in (5, 6, 5):
            obs, info = env.reset(seed=seed, options={"init_state": "sampled"})
            assert info["init_state"] == "sampled" and info["premise_ok"]
            scenes.append(env.unwrapped.placement_state)
        np.testing.assert_array_equal(scenes[0], scenes[2])
        scene = env.unwrapped.scene
        assert np.abs(scene.object_positions(scenes[0]) - scene.object_positions(scenes[1])).max() > 1e-3
        fixed = np.array([s[1:8] for s in scene.init_states])  # [time, qpos, qvel]: the Panda's 7 joints come first
        sampled = np.array([env.reset(seed=s, options={"init_state": "sampled"})[0]["proprio"][:7] for s in range(12)])
        assert np.allclose(fixed.mean(0), sampled.mean(0), atol=3 * ROBOT_INIT_NOISE)
        assert 0.5 * ROBOT_INIT_NOISE < sampled.std(0).mean() < 2 * ROBOT_INIT_NOISE  # noisy, as the fixed states
        with pytest.raises(ValueError, match="or 'sampled'"):
            env.reset(options={"init_state": "fresh"})
    finally:
        env.close()


def test_sampled_scenes_put_objects_on_their_fixtures():
    """LIBERO-Spatial 7 starts with a bowl on the stove and one on the cabinet.

    LIBERO's soft reset places them up to 1.9 m off; sampled scenes rebuild the model first, so the
    task's premises hold after settling.
    """
    import gymnasium as gym

    env = gym.make("MuGIL/LIBERO-Spatial", task_id=7, obs_mode="state")
    try:
        for seed in (11, 12):
            _, info = env.reset(seed=seed, options={"init_state": "sampled"})
            assert info["premise_ok"]
            bowls = env.unwrapped.scene.object_positions(env.unwrapped.scene.flat_state())[:2]
            assert np.all(np.abs(bowls[:, :2]) < 0.45) and np.all(bowls[:, 2] < 1.3)  # on the table's fixtures
        _, info = env.reset(seed=3, options={"init_state": 3})  # fixed init states keep the fast soft reset
        assert info["premise_ok"]
    finally:
        env.close()
