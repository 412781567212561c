"""Bad-input catalogue: each bad input raises an error naming what was expected and what came.

Items already tested elsewhere (listed in the README's catalogue) are not repeated here: actions
(``tests/envs/test_env.py::test_bad_actions_raise``), task ids and init states
(``tests/envs/test_suites.py``, ``tests/envs/test_env.py::test_bad_reset_options_raise``), obs
modes (``tests/envs/test_registration.py``), a truncated HDF5 or one of another suite
(``tests/demos/test_demos.py::test_bad_files_give_clear_errors``), a dataset without labels
(``tests/agents/test_data.py::test_mugil_needs_labels_and_state_needs_object_state``) and a
checkpoint of another agent (``tests/agents/test_models.py::test_checkpoint_round_trip_gives_identical_actions``).
"""

from __future__ import annotations

import ctypes.util
import os
import shutil
import subprocess
import sys

import gymnasium as gym
import h5py
import pytest
import torch

import mugil_envs  # noqa: F401  (registers the ids)
from agents.checkpoint import load_agent
from agents.data import MissingLabelsError
from agents.mdt.config import MDTConfig
from agents.mugil.config import MuGILConfig
from agents.train import train
from mugil_envs.demos import DemoFileError, load, write_demo_file
from mugil_envs.env import LiberoEnv
from mugil_envs.tasks.suites import get_task

OBJECT_0, OBJECT_1 = get_task("LIBERO-Object", 0), get_task("LIBERO-Object", 1)


# --- env ------------------------------------------------------------------------------------


def test_unknown_suite_and_language_mode_name_the_choices():
    with pytest.raises(ValueError, match=r"unknown suite 'LIBERO-11'; expected one of \['LIBERO-Goal'"):
        LiberoEnv("LIBERO-11")
    with pytest.raises(gym.error.NameNotFound, match="LIBERO-11"):
        gym.make("MuGIL/LIBERO-11")
    with pytest.raises(
        ValueError,
        match=r"language_mode must be one of \['coarse', 'fine', 'both', "
        r"'non_semantic'\], got 'medium'",
    ):
        gym.make("MuGIL/LIBERO-Goal", language_mode="medium")
    with pytest.raises(ValueError, match=r"reward_mode must be one of \['sparse', 'stages'\], got 'dense'"):
        gym.make("MuGIL/LIBERO-Goal", reward_mode="dense")


# --- demonstration files --------------------------------------------------------------------


def test_empty_and_corrupt_hdf5_files(tmp_path):
    empty = tmp_path / "empty_demo.hdf5"
    empty.write_bytes(b"")
    with pytest.raises(DemoFileError, match="empty_demo.hdf5: not a readable HDF5 file"):
        load(empty)
    no_groups = tmp_path / "no_groups_demo.hdf5"
    h5py.File(no_groups, "w").close()
    with pytest.raises(DemoFileError, match=r"expected a top-level 'data' group \(LIBERO layout\), found \[\]"):
        load(no_groups)
    garbage = tmp_path / "garbage_demo.hdf5"
    garbage.write_bytes(b"\x89HDF\r\n\x1a\n" + os.urandom(4096))  # the HDF5 signature, then noise
    with pytest.raises(DemoFileError, match="not a readable HDF5 file"):
        load(garbage)
    no_demos = tmp_path / "no_demos_demo.hdf5"
    write_demo_file(no_demos, OBJECT_0, [], {})
    with pytest.raises(DemoFileError, match="'data' holds no demo_i groups"):
        load(no_demos)


def test_hdf5_of_another_task_of_the_same_suite_or_of_no_suite(tmp_path):
    path = tmp_path / "object0_demo.hdf5"
    write_demo_file(path, OBJECT_0, [], {})
    with pytest.raises(DemoFileError, match="expected demos of LIBERO-Object task 1 .* holds LIBERO-Object task 0"):
        load(path, expect_task=OBJECT_1)
    with h5py.File(path, "a") as f:
        f["data"].attrs["bddl_file_name"] = "my_suite/stack_the_cups.bddl"
    with pytest.raises(DemoFileError, match="'my_suite/stack_the_cups.bddl' is not a task of the LIBERO suites"):
        load(path)


# --- training data, checkpoints and configs -------------------------------------------------


def test_mugil_training_on_unannotated_demos_says_how_to_annotate(expert_demos, tmp_path):
    with pytest.raises(MissingLabelsError, match=r"lacks the MuGIL labels .*python -m mugil_envs.annotate"):
        train("mugil", expert_demos[0], tmp_path, preset="smoke", progress=False)


def test_resuming_another_agent_preset_or_config_is_refused(reference_training, tmp_path):
    run, cache = reference_training
    with pytest.raises(ValueError, match="the checkpoint is a mdt / smoke run, asked to resume mugil / smoke"):
        train("mugil", "unused", run, preset="smoke", resume=True, cache_dir=cache)
    with pytest.raises(ValueError, match="the checkpoint is a mdt / smoke run, asked to resume mdt / quick"):
        train("mdt", "unused", run, preset="quick", resume=True, cache_dir=cache)
    with pytest.raises(ValueError, match=r"only epochs may change, got \['latent_dim'\]"):
        train("mdt", "unused", run, overrides={"latent_dim": 32}, resume=True, cache_dir=cache)
    with pytest.raises(FileNotFoundError, match="no checkpoint at"):
        train("mdt", "unused", tmp_path, resume=True)


def test_loading_a_checkpoint_of_another_agent_or_no_checkpoint(reference_training, tmp_path):
    checkpoint = reference_training[0] / "checkpoint.pt"
    with pytest.raises(ValueError, match="expected a 'mugil' checkpoint, got one of 'mdt'"):
        load_agent(checkpoint, expect="mugil")
    other = tmp_path / "weights.pt"
    torch.save({"state_dict": {}}, other)
    with pytest.raises(ValueError, match="expected an agents.train checkpoint of format 1, got None"):
        load_agent(other)


@pytest.mark.parametrize("keep", [0, 10_000], ids=["empty", "truncated"])
def test_truncated_checkpoint_is_a_clear_error(reference_training, tmp_path, keep):
    broken = tmp_path / "checkpoint.pt"
    shutil.copy(reference_training[0] / "checkpoint.pt", broken)
    broken.write_bytes(broken.read_bytes()[:keep])
    with pytest.raises(ValueError, match="checkpoint.pt: not a readable checkpoint"):
        load_agent(broken)


@pytest.mark.parametrize(
    ("cls", "overrides", "match"),
    [
        (MDTConfig, {"batch_size": -1}, "batch_size must be >= 1, got -1"),
        (MDTConfig, {"chunk": 0}, "chunk must be >= 1, got 0"),
        (MDTConfig, {"lr_phases": (0.5, 0.5, 0.5)}, r"lr_phases must be three non-negative shares summing to 1"),
        (MDTConfig, {"mgf_mask_ratio": 1.5}, r"mgf_mask_ratio must be in \(0, 1\), got 1.5"),
        (MDTConfig, {"obs_mode": "depth"}, r"obs_mode must be one of \['rgb', 'state'\], got 'depth'"),
        (MDTConfig, {"latent_dim": 62}, "latent_dim 62 must be divisible by n_heads 4"),
        (
            MuGILConfig,
            {"language_ratios": (0.5, 0.5, 0.5)},
            r"language ratios must be \(p_coarse, p_fine, p_both\) >= 0 summing to 1, got \(0.5, 0.5, 0.5\)",
        ),
        (MuGILConfig, {"language_ratios": (1.2, -0.2, 0.0)}, r"language ratios must be .* got \(1.2, -0.2, 0.0\)"),
        (MuGILConfig, {"sal_weight": -1}, "sal_weight must be >= 0, got -1"),
        (MDTConfig, {"execute_steps": 11}, r"execute_steps must lie in \[1, chunk=10\], got 11"),
        (MuGILConfig, {"sal_input": "decoder"}, r"sal_input must be one of \['pooled', 'observation'\], got 'decoder'"),
        (MDTConfig, {"epochs": 1, "weights": 3}, r"unknown MDTConfig fields \['weights'\]"),
        (MDTConfig, {"image_size": -32}, "image_size must be >= 1, got -32"),
        (MDTConfig, {"latent_dim": -64}, "latent_dim must be >= 1, got -64"),
        (MDTConfig, {"n_heads": 0}, "n_heads must be >= 1, got 0"),
        (MDTConfig, {"n_enc_layers": -1}, "n_enc_layers must be >= 1, got -1"),
        (MDTConfig, {"resnet_width": 0}, "resnet_width must be >= 1, got 0"),
        (MDTConfig, {"lr": -1e-4}, "lr must be > 0, got -0.0001"),
    ],
)
def test_invalid_config_values_name_the_field_and_value(cls, overrides, match):
    with pytest.raises(ValueError, match=match):
        cls.preset("smoke", **overrides)


# --- no working GL backend ------------------------------------------------------------------

_RENDER = "import gymnasium as gym, mugil_envs; gym.make('MuGIL/LIBERO-Object', camera_size=32).reset(seed=0)"
_BROKEN_GL = [
    pytest.param({"MUJOCO_GL": "egl", "__EGL_VENDOR_LIBRARY_FILENAMES": "/nonexistent.json"}, id="egl-without-driver"),
    pytest.param({"MUJOCO_GL": "bogus"}, id="unknown-backend"),
    pytest.param(
        {"MUJOCO_GL": "osmesa"},
        id="osmesa-not-installed",
        marks=pytest.mark.skipif(ctypes.util.find_library("OSMesa") is not None, reason="libOSMesa is installed"),
    ),
]


@pytest.mark.sim
@pytest.mark.parametrize("broken", _BROKEN_GL)
def test_no_working_gl_backend_names_mujoco_gl_and_the_packages(broken):
    env = {**os.environ, **broken}
    done = subprocess.run([sys.executable, "-c", _RENDER], env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode != 0
    assert "mugil_envs.sim.gl.GLBackendError: " in done.stderr, done.stderr[-2000:]
    for needle in (f"MUJOCO_GL={broken['MUJOCO_GL']!r}", "MUJOCO_GL=egl", "MUJOCO_GL=osmesa", "libegl1", "libosmesa6"):
        assert needle in done.stderr
