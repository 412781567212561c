"""Record one scripted-expert episode as the arrays of one LIBERO demo (plus our labels)."""

from __future__ import annotations

import numpy as np

from mugil_envs import constants as C
from mugil_envs.demos.schema import OBJECT_STATE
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


def record_episode(env, init_state: int, seed: int = 0) -> dict | None:
    """Run the expert from ``init_state`` in ``env`` (a MuGIL env, ``obs_mode="rgb+state"``, both cameras).

    Returns the demo's arrays and attributes (observations recorded *before* each action), or
    ``None`` when the expert fails within the time limit.
    """
    obs, info = env.reset(seed=seed, options={"init_state": init_state})
    scene, tracker = env.unwrapped._scene, env.unwrapped._tracker
    expert = ScriptedExpert(env.unwrapped)
    expert.reset()
    rows: dict[str, list] = {
        k: []
        for k in ("actions", "states", "robot", "agentview", "wrist", "object", "stage", "tracker_stage", "primitive")
    }
    model_file = scene.model_xml()
    success = False
    while True:
        action, primitive = expert.act()
        robot = scene.robot_obs()
        rows["actions"].append(action)
        rows["states"].append(scene.flat_state())
        rows["robot"].append(robot)
        rows["agentview"].append(obs[C.OBS_AGENTVIEW])
        rows["wrist"].append(obs[C.OBS_WRIST])
        rows["object"].append(obs[C.OBS_STATE])
        rows["stage"].append(expert.stage_index)  # the plan stage whose primitive acts: true boundaries
        rows["tracker_stage"].append(info["stage"])  # the env's ordered stage predicate before acting
        rows["primitive"].append(PRIMITIVES.index(primitive))
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            success = bool(info["is_success"])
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
            "agentview_rgb": np.asarray(rows["agentview"], np.uint8),
            "eye_in_hand_rgb": np.asarray(rows["wrist"], np.uint8),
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
        "init_state_index": init_state,
    }
