"""Record one scripted-expert episode as the arrays of one LIBERO demo (plus our labels)."""

from __future__ import annotations

import numpy as np

from mugil_envs import constants as C
from mugil_envs.demos.schema import OBJECT_STATE
from mugil_envs.env import SAMPLED
from mugil_envs.expert import PRIMITIVES, ScriptedExpert

__all__ = ["record_episode"]


def _axis_angle(quat_xyzw: np.ndarray) -> np.ndarray:
    """(3,) axis-angle of an xyzw quaternion (robosuite's ``quat2axisangle``)."""
    q = np.asarray(quat_xyzw, np.float64)
    w = np.clip(q[3], -1.0, 1.0)
    den = np.sqrt(1.0 - w * w)
    if den < 1e-8:
        return np.zeros(3)
    return q[:3] * 2.0 * np.arccos(w) / den


def record_episode(env, seed: int, init_state: int | str = SAMPLED) -> dict | None:
    """Run the expert in ``env`` (a MuGIL env with ``state`` in its ``obs_mode``) from one reset.

    ``init_state`` is ``"sampled"`` (default: a fresh scene from LIBERO's placement samplers,
    drawn from ``seed``) or a fixed init state's index. Camera frames are recorded for the env's
    cameras (none in ``obs_mode="state"``). Returns the demo's arrays and attributes
    (observations recorded *before* each action), or ``None`` when the expert fails within the
    time limit, when the scene fails the task's premises after settling, or when MuJoCo reset an
    unstable simulation during it (``info["sim_stable"]``).
    """
    obs, info = env.reset(seed=seed, options={"init_state": init_state})
    if not info["premise_ok"]:  # the scene broke the task's BDDL :init (an object slid or fell while settling)
        return None
    scene, tracker = env.unwrapped.scene, env.unwrapped.tracker
    expert = ScriptedExpert(env.unwrapped)
    expert.reset()
    cameras = {key: name for key, name in ((C.OBS_AGENTVIEW, "agentview"), (C.OBS_WRIST, "wrist")) if key in obs}
    rows: dict[str, list] = {
        k: []
        for k in ("actions", "states", "robot", "object", "stage", "tracker_stage", "primitive", *cameras.values())
    }
    model_file = scene.model_xml()
    success = False
    while True:
        action, primitive = expert.act()
        robot = scene.robot_obs()
        rows["actions"].append(action)
        rows["states"].append(scene.flat_state())
        rows["robot"].append(robot)
        for key, name in cameras.items():
            rows[name].append(obs[key])
        rows["object"].append(obs[C.OBS_STATE])
        rows["stage"].append(expert.stage_index)  # the plan stage whose primitive acts: true boundaries
        rows["tracker_stage"].append(info["stage"])  # the env's ordered stage predicate before acting
        rows["primitive"].append(PRIMITIVES.index(primitive))
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            success = bool(info["is_success"]) and info["sim_stable"]
            break
    if not success:
        return None
    t = len(rows["actions"])
    joint = np.array([r["robot0_joint_pos"] for r in rows["robot"]])
    gripper = np.array([r["robot0_gripper_qpos"] for r in rows["robot"]])
    eef_pos = np.array([r["robot0_eef_pos"] for r in rows["robot"]])
    eef_quat = np.array([r["robot0_eef_quat"] for r in rows["robot"]])
    ee_ori = np.array([_axis_angle(q) for q in eef_quat])
    last = np.zeros(t, np.uint8)
    last[-1] = 1
    stage_names = [s.name for s in tracker.plan.stages] + ["done"]
    return {
        "actions": np.asarray(rows["actions"], np.float64),
        "states": np.asarray(rows["states"]),
        "robot_states": np.hstack([gripper, eef_pos, eef_quat]),
        "rewards": last,
        "dones": last.copy(),
        "obs": {
            **{key: np.asarray(rows[name], np.uint8) for key, name in cameras.items()},
            "joint_states": joint,
            "gripper_states": gripper,
            "ee_states": np.hstack([eef_pos, ee_ori]),
            "ee_pos": eef_pos,
            "ee_ori": ee_ori,
            OBJECT_STATE: np.asarray(rows["object"], np.float32),
        },
        "labels": {
            "stage": np.asarray(rows["stage"], np.int16),
            "tracker_stage": np.asarray(rows["tracker_stage"], np.int16),
            "primitive": np.asarray(rows["primitive"], np.int8),
        },
        "label_attrs": {"stage_names": stage_names, "primitive_names": list(PRIMITIVES)},
        "model_file": model_file,
        "init_state": np.asarray(rows["states"][0]),
        "attrs": {
            "reset_seed": int(seed),
            "init_source": str(init_state),  # "sampled", or the fixed init state's index
            "placement_state": np.asarray(env.unwrapped.placement_state),  # the scene before settling
        },
    }
