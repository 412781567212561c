"""Determinism across processes: vector-env workers, and training losses of a fixed seed on the CPU.

In-process rollout determinism, fixture placement included, is
``tests/envs/test_env.py::test_same_seed_and_options_give_identical_episodes`` and
``::test_fixture_placement_follows_the_seed_not_the_global_rng``.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch
from reliability_jobs import TRAIN_SAVE_EVERY, TRAIN_STEPS

import mugil_envs  # noqa: F401  (registers the ids)
from agents.checkpoint import load_checkpoint
from agents.train import train
from mugil_envs.constants import OBS_AGENTVIEW


@pytest.mark.sim
def test_vector_env_workers_draw_from_their_own_seeds():
    envs = gym.make_vec(
        "MuGIL/LIBERO-Goal",
        num_envs=2,
        vectorization_mode="async",
        vector_kwargs={"context": "spawn"},
        task_id=0,
        camera_size=32,
        render_quality="fast",
    )
    try:
        options = {"init_state": 0}
        obs, _ = envs.reset(seed=0, options=options)  # gymnasium gives the workers seeds 0 and 1
        frames = obs[OBS_AGENTVIEW]
        assert not np.array_equal(frames[0], frames[1])  # different fixture placements
        obs, _ = envs.reset(seed=[5, 5], options=options)
        np.testing.assert_array_equal(obs[OBS_AGENTVIEW][0], obs[OBS_AGENTVIEW][1])
        actions = np.random.default_rng(0).uniform(-1, 1, (4, 1, 7)).repeat(2, axis=1).astype(np.float32)
        for action in actions:
            obs, *_ = envs.step(action)
            np.testing.assert_array_equal(obs[OBS_AGENTVIEW][0], obs[OBS_AGENTVIEW][1])
            np.testing.assert_array_equal(obs["proprio"][0], obs["proprio"][1])
    finally:
        envs.close()


def test_training_with_a_fixed_seed_gives_the_same_losses_in_another_process(
    expert_demos, reference_training, tmp_path
):
    run, cache = reference_training  # trained by `python -m agents.train` in a subprocess
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # as the subprocess (--threads 1)
    try:
        train(
            "mdt",
            expert_demos[0],
            tmp_path,
            preset="smoke",
            overrides={"epochs": 1, "steps_per_epoch": TRAIN_STEPS},
            cache_dir=cache,
            log_every=1,
            save_every=TRAIN_SAVE_EVERY,
            progress=False,
        )
    finally:
        torch.set_num_threads(threads)
    ours = [row["loss"] for row in load_checkpoint(tmp_path / "checkpoint.pt")["history"]]
    theirs = [row["loss"] for row in load_checkpoint(run / "checkpoint.pt")["history"]]
    assert len(ours) == TRAIN_STEPS and ours == theirs
    assert len(set(ours)) == TRAIN_STEPS  # real, changing losses
