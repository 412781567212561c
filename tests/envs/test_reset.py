"""Soft resets (model kept) give exactly the episodes of LIBERO's hard resets (model rebuilt)."""

import numpy as np
import pytest

from mugil_envs.suites import get_task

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
    from mugil_envs.scene import LiberoScene

    actions = np.random.default_rng(0).uniform(-1, 1, (15, 7))
    hard, soft = LiberoScene(get_task(suite, task_id), hard_reset=True), LiberoScene(get_task(suite, task_id))
    try:
        np.testing.assert_array_equal(_episodes(hard, actions), _episodes(soft, actions))
    finally:
        hard.close()
        soft.close()
