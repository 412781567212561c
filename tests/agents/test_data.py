"""The training dataset over annotated demo files (agents.data)."""

from __future__ import annotations

import shutil

import h5py
import numpy as np
import pytest
import torch
from scipy import stats

from agents.data import DemoDataset, EpochBatchSampler, MissingLabelsError
from mugil_envs.demos import DemoFileError, find_demo_files, load
from mugil_envs.tasks.instructions import both_instruction, non_semantic_instruction
from mugil_envs.tasks.stages import plan_for

MUGIL = {"language_ratios": (0.6, 0.1, 0.3), "need_labels": True}


def _file(root):
    return find_demo_files(root)[0]


def test_samples_are_the_files_steps_upright_with_padded_chunks(annotated_demos):
    dataset = DemoDataset(
        annotated_demos,
        obs_mode="rgb",
        cameras=("agentview", "eye_in_hand"),
        chunk=10,
        future_offset=3,
        goal_window=49,
        **MUGIL,
    )
    with load(_file(annotated_demos)) as demos:
        group, labels = demos.demo(1), demos.labels(1)
        actions, frames = group["actions"][()], group["obs/agentview_rgb"][()]
        wrist = group["obs/eye_in_hand_rgb"][()]
    t0 = int(dataset.demo_lengths[0])
    last = len(actions) - 1
    for t in (0, 5, last - 4, last):
        b = dataset.__getitems__([t0 + t])
        np.testing.assert_array_equal(b["agentview_rgb"][0].numpy(), frames[t, ::-1])  # stored flipped -> upright
        np.testing.assert_array_equal(b["eye_in_hand_rgb"][0].numpy(), wrist[t, ::-1])
        np.testing.assert_array_equal(b["future_agentview_rgb"][0].numpy(), frames[min(t + 3, last), ::-1])
        rows = np.minimum(np.arange(t, t + 10), last)  # the last action repeats past the end
        np.testing.assert_allclose(b["action"][0].numpy(), actions[rows], rtol=1e-6)
        assert b["stage"][0] == labels["stage_label"][t]
        goal = b["goal_agentview_rgb"][0].numpy()
        assert any(np.array_equal(goal, frames[k, ::-1]) for k in range(min(t + 1, last), min(t + 49, last) + 1))
    assert "goal_eye_in_hand_rgb" not in b  # the visual goal is the static camera's


def test_state_observations_are_the_envs_proprio_and_state(annotated_demos):
    dataset = DemoDataset(annotated_demos, obs_mode="state", future_offset=None, goal_window=None)
    assert "agentview_rgb" not in dataset.arrays  # state mode loads no images
    with load(_file(annotated_demos)) as demos:
        group = demos.demo(0)
        proprio = np.concatenate([group["obs/joint_states"][()], group["robot_states"][()]], axis=1)
        state = group["obs/object_state"][()]
    b = dataset.__getitems__([7])
    np.testing.assert_allclose(b["proprio"][0].numpy(), proprio[7], rtol=1e-6)  # = env obs "proprio" (16,)
    np.testing.assert_array_equal(b["state"][0].numpy(), state[7])
    assert b["proprio"].shape == (1, 16) and "stage" not in b  # MDT: no labels needed


def test_language_modes_follow_the_ratios_and_name_the_right_instruction(annotated_demos):
    dataset = DemoDataset(annotated_demos, obs_mode="state", future_offset=None, goal_window=None, seed=3, **MUGIL)
    idx = torch.randint(len(dataset), (30_000,), generator=torch.Generator().manual_seed(0)).tolist()
    b = dataset.__getitems__(idx)
    counts = np.bincount(b["language_mode"].numpy(), minlength=3)
    test = stats.chisquare(counts, np.array([0.6, 0.1, 0.3]) * len(idx))
    assert test.pvalue > 1e-3, f"mode counts {counts} do not follow 0.6:0.1:0.3 (chi2 {test.statistic:.1f})"
    with load(_file(annotated_demos)) as demos:
        task, labels = demos.task, [demos.labels(i) for i in range(demos.num_demos)]
    assert labels[0]["fine_instructions"] == [s.fine for s in plan_for(task).stages]  # the template annotator
    fine = [label["fine_instructions"][j] for label in labels for j in label["segment"]]  # per global step
    for i, mode, text_id in zip(idx[:400], b["language_mode"][:400], b["language_index"][:400], strict=True):
        expected = [task.language, fine[i], both_instruction(task.language, fine[i])][int(mode)]
        assert dataset.texts[int(text_id)] == expected


def test_non_semantic_fine_instructions(annotated_demos):
    dataset = DemoDataset(
        annotated_demos, obs_mode="state", future_offset=None, goal_window=None, fine_kind="non_semantic", **MUGIL
    )
    with load(_file(annotated_demos)) as demos:
        task = demos.task
    assert non_semantic_instruction(task.index, 1) in dataset.texts
    assert both_instruction(task.language, non_semantic_instruction(task.index, 0)) in dataset.texts
    assert not any("gripper" in t for t in dataset.texts)


def test_mugil_needs_labels_and_state_needs_object_state(expert_demos, tmp_path):
    with pytest.raises(MissingLabelsError, match="mugil_envs.annotate"):  # the expert's files: no annotator labels
        DemoDataset(expert_demos[0], obs_mode="state", **MUGIL)
    DemoDataset(expert_demos[0], obs_mode="state")  # MDT trains on them (coarse only)
    copy = tmp_path / "official_like" / "x_demo.hdf5"
    copy.parent.mkdir()
    shutil.copy(_file(expert_demos[0]), copy)
    with h5py.File(copy, "a") as f:
        for demo in f["data"].values():
            del demo["obs/object_state"]
    with pytest.raises(DemoFileError, match="object_state.*obs_mode='rgb'"):
        DemoDataset(copy.parent, obs_mode="state")
    assert len(DemoDataset(copy.parent, obs_mode="rgb")) > 0


def test_batch_sampler_resumes_exactly_and_splits_ranks():
    full = EpochBatchSampler(100, 8, seed=1)
    batches = [b for b, _ in zip(full, range(30), strict=False)]
    resumed = [b for b, _ in zip(EpochBatchSampler(100, 8, seed=1, start_batch=17), range(13), strict=False)]
    assert resumed == batches[17:]
    assert sorted(sum(batches[:12], [])) == sorted(set(sum(batches[:12], [])))  # one pass: no repeats
    r0, r1 = (next(iter(EpochBatchSampler(100, 8, seed=1, rank=r, world=2))) for r in (0, 1))
    assert not set(r0) & set(r1)
    with pytest.raises(ValueError, match="cannot fill"):
        EpochBatchSampler(10, 8, world=2)
