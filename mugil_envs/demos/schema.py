"""LIBERO's demonstration HDF5 layout, and our namespaced label group.

Per file ``data`` attrs: ``problem_info`` (JSON), ``env_args`` (JSON), ``bddl_file_name``,
``num_demos``, ``total``. Per demo ``data/demo_i`` attrs ``model_file``, ``init_state``,
``num_samples`` and the datasets below (T = num_samples). Our labels live in
``data/demo_i/mugil/`` and are optional to the reader.
"""

from __future__ import annotations

LABEL_GROUP = "mugil"
"""Namespaced per-demo group with our labels; official files do not have it."""

DEMO_DATASETS = {
    "actions": (7,),
    "states": None,  # (T, 1 + nq + nv), task specific
    "robot_states": (9,),
    "rewards": (),
    "dones": (),
}
"""Required per-demo datasets -> trailing shape (None: any)."""

OBS_DATASETS = {
    "agentview_rgb": None,  # (T, H, W, 3)
    "eye_in_hand_rgb": None,
    "joint_states": (7,),
    "gripper_states": (2,),
    "ee_states": (6,),
    "ee_pos": (3,),
    "ee_ori": (3,),
}
"""Required ``obs/`` datasets -> trailing shape (None: an image, checked as (H, W, 3)).

Official files hold both image datasets; ours hold those of the cameras they record (file attribute
``cameras``), possibly none."""
IMAGE_DATASETS = tuple(name for name, shape in OBS_DATASETS.items() if shape is None)
"""The image datasets of an official LIBERO file."""

OBJECT_STATE = "object_state"
"""Optional ``obs/`` dataset in our files: the env's privileged ``state`` observation, float32
(T, STATE_DIM), for ``obs_mode="state"`` agents. Official files do not have it."""

FILE_ATTRS = ("problem_info", "env_args", "bddl_file_name", "num_demos", "total")
DEMO_ATTRS = ("model_file", "init_state", "num_samples")

LABEL_DATASETS = ("stage", "primitive")
"""Per-step int arrays in :data:`LABEL_GROUP`; its attrs hold ``stage_names``, ``primitive_names``,
``render_quality``, ``image_flip``, ``obs_convention`` and ``source``."""

OBS_CONVENTION_OURS = "pre-action"
"""Ours pair (o_t, a_t): the observation recorded before the action. Official files pair the
observation *after* the action with it (:data:`OBS_CONVENTION_OFFICIAL`, LIBERO's ``create_dataset.py``)."""

OBS_CONVENTION_OFFICIAL = "post-action"
"""What a file without ``obs_convention`` (an official LIBERO file) pairs with each action."""
