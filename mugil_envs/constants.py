"""Observation keys, shapes and option values shared by env, datasets and agents."""

OBS_AGENTVIEW = "agentview_rgb"
"""Static third-person camera, uint8 (H, W, 3), upright."""
OBS_WRIST = "eye_in_hand_rgb"
"""Wrist camera, uint8 (H, W, 3), upright."""
OBS_PROPRIO = "proprio"
"""float32 (16,): joint pos (7), gripper finger qpos (2), eef pos (3), eef quat xyzw (4)."""
OBS_STATE = "state"
"""Privileged float32 (STATE_DIM,): object poses and fixture joints, zero padded."""

CAMERA_KEYS = {"agentview": OBS_AGENTVIEW, "eye_in_hand": OBS_WRIST}
"""Our camera names -> observation keys."""
MUJOCO_CAMERAS = {"agentview": "agentview", "eye_in_hand": "robot0_eye_in_hand"}
"""Our camera names -> MuJoCo camera names in LIBERO scenes."""

PROPRIO_DIM = 16
MAX_OBJECTS = 10
"""Movable-object slots in ``state`` (the largest LIBERO task has 8)."""
MAX_FIXTURE_JOINTS = 8
"""Articulated fixture joint slots in ``state`` (drawers, knobs, doors)."""
STATE_DIM = 7 * MAX_OBJECTS + MAX_FIXTURE_JOINTS
"""Per object: pos (3) + quat xyzw (4); then one qpos per fixture joint."""

ACTION_DIM = 7
"""OSC_POSE delta: dx, dy, dz, dax, day, daz (world frame), gripper (-1 open, +1 close)."""
OPEN_GRIPPER_NOOP = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0)
"""The settle action of OpenVLA, OpenVLA-OFT and lerobot."""

OBS_MODES = ("rgb", "state", "rgb+state")
LANGUAGE_MODES = ("coarse", "fine", "both", "non_semantic")
REWARD_MODES = ("sparse", "stages")
IMAGE_FLIPS = ("none", "vertical", "horizontal")
"""Applied to upright frames: ``vertical`` = official LIBERO HDF5 / raw robosuite
orientation; ``horizontal`` = OpenVLA / OFT / lerobot's 180-degree-rotated raw frames."""
RENDER_QUALITIES = ("full", "fast")
"""``full``: LIBERO's meshes; ``fast``: decimated visual meshes (:mod:`mugil_envs.sim.fast_render`)."""

ARTICULATED_JOINT_TYPES = (2, 3)
"""MuJoCo joint types of drawers, doors and knobs (``mjJNT_SLIDE``, ``mjJNT_HINGE``)."""

PHYSICS_MODES = ("exact", "lean", "robosuite")
"""``exact``: robosuite's control loop without its Python overhead, bit-identical to LIBERO's env
(:mod:`mugil_envs.sim.control`); ``lean``: one MuJoCo pass per substep, faster, not bit-identical (opt-in,
never pooled with the others); ``robosuite``: robosuite's own loop, for reference."""
