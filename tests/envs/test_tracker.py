"""Stage predicates on the live simulator: zero actions stay put; driven rollouts walk the stages."""

import gymnasium as gym
import numpy as np
import pytest

import mugil_envs  # noqa: F401

pytestmark = pytest.mark.sim


def _make(suite, task_id, init_state=0):
    env = gym.make(f"MuGIL/{suite}", task_id=task_id, obs_mode="state", language_mode="fine").unwrapped
    env.reset(seed=0, options={"init_state": init_state})
    return env


def _eef(env):
    scene = env.scene
    return scene.sim.data.site_xpos[scene.base.robots[0].eef_site_id].copy()


def _fingers_yaw(env):
    gripper, data = env.scene.base.robots[0].gripper, env.scene.sim.data
    left, right = (data.get_geom_xpos(gripper.important_geoms[k][0]) for k in ("left_fingerpad", "right_fingerpad"))
    return float(np.arctan2(*(left - right)[1::-1]))


def _move(env, target, gripper, steps=60, yaw=None):
    """A proportional OSC controller: drive the grip site to ``target`` (and the finger axis to ``yaw``)."""
    info = None
    for _ in range(steps):
        error = np.asarray(target) - _eef(env)
        turn = 0.0 if yaw is None else float(np.angle(np.exp(1j * (yaw - _fingers_yaw(env)))))
        action = np.zeros(7)
        action[:3], action[5], action[6] = np.clip(error * 20, -1, 1), np.clip(2 * turn, -1, 1), gripper
        *_, info = env.step(action)
        if np.linalg.norm(error) < 0.005 and abs(turn) < 0.03:
            break
    return info


def _set_joint(env, joint, value):
    scene = env.scene
    scene.sim.data.set_joint_qpos(joint, value)
    scene.sim.forward()


def test_zero_actions_stay_at_stage_zero_with_no_flags():
    env = _make("LIBERO-10", 3)
    try:
        for _ in range(20):
            *_, info = env.step(np.zeros(7))
        assert info["stage"] == 0 and not any(info["stages_reached"]) and info["stage_progress"] == 0.0
        assert info["num_stages"] == 6 and info["language"] == "move the gripper towards the black bowl"
    finally:
        env.close()


def test_pick_and_place_walks_reach_grasp_carry_place_in_order():
    env = _make("LIBERO-Object", 0)
    scene, obj = env.scene, "alphabet_soup_1"
    joint = scene.base.objects_dict[obj].joints[-1]
    try:
        _move(env, _eef(env) + [0, 0, 0.1], -1)
        pose = scene.sim.data.get_joint_qpos(joint).copy()
        pose[:3] = _eef(env) - [0, 0, 0.03]  # put the can into the open hand, hold it there while closing
        stages = []
        for _ in range(10):
            _set_joint(env, joint, pose)
            scene.sim.data.set_joint_qvel(joint, np.zeros(6))
            *_, info = env.step(np.array([0, 0, 0, 0, 0, 0, 1.0]))
            stages.append(info["stage"])
        assert info["stage"] == 2 and info["stages_reached"] == [True, True, False, False]
        assert info["language"] == "move the alphabet soup above the basket"
        basket = scene.sim.data.get_site_xpos("basket_1_contain_region").copy()
        info = _move(env, basket + [0, 0, 0.15], 1, steps=80)
        assert info["stage"] == 3 and not info["is_success"]
        for _ in range(15):
            *_, info = env.step(np.array([0, 0, 0, 0, 0, 0, -1.0]))
        assert info["stage"] == 4 and all(info["stages_reached"]) and info["is_success"]
        assert info["stage_name"] == "done" and info["stage_progress"] == 1.0
        assert stages == sorted(stages)  # never goes back
    finally:
        env.close()


def _articulated_walk(suite, task_id, body, joint, value, approach, yaw=None):
    """Drive the gripper to ``body``'s handle through ``approach`` offsets, then set ``joint`` to ``value``."""
    env = _make(suite, task_id)
    scene = env.scene
    try:
        model, body_id = scene.model, scene.sim.model.body_name2id(body)
        geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] == body_id and model.geom_contype[g]]
        handle = min(geoms, key=lambda g: float(np.prod(model.geom_size[g])))  # the handle is its smallest geom
        target = scene.sim.data.geom_xpos[handle].copy()
        for offset in (*approach, (0, 0, 0)):  # way-points clear of the fixture
            info = _move(env, target + np.asarray(offset), -1, steps=120, yaw=yaw)
        reached = info["stages_reached"][0]
        _set_joint(env, joint, value)
        *_, info = env.step(np.zeros(7))
        return reached, info
    finally:
        env.close()


def test_knob_reach_then_turn_on():
    reached, info = _articulated_walk(
        "LIBERO-Goal", 7, "flat_stove_1_button", "flat_stove_1_button", 1.0, [(0, 0, 0.1)]
    )
    assert reached and info["stage"] == 2 and info["is_success"]


def test_drawer_reach_handle_then_pull_open():
    # the fingers must open along x: a hand spread along y hits the drawer front first
    reached, info = _articulated_walk(
        "LIBERO-Goal",
        0,
        "wooden_cabinet_1_cabinet_middle",
        "wooden_cabinet_1_middle_level",
        -0.16,
        [(0, 0.12, 0.15), (0, 0.12, 0)],
        yaw=0.0,
    )
    assert reached and info["stage"] == 2 and info["is_success"] and info["stage_name"] == "done"


def test_flags_latch_out_of_order_while_the_ordered_stage_waits():
    env = _make("LIBERO-10", 9)  # mug into the microwave (stages 0-3), then close the door (4-5)
    try:
        _set_joint(env, "microwave_1_microjoint", 0.0)
        *_, info = env.step(np.zeros(7))
        assert info["stages_reached"][5] and info["stage"] == 0  # closed early: flag set, stage unchanged
        _set_joint(env, "microwave_1_microjoint", -1.5)
        *_, info = env.step(np.zeros(7))
        assert info["stages_reached"][5]  # latched
    finally:
        env.close()


def test_push_reach_then_push():
    env = _make("LIBERO-Goal", 5)
    scene = env.scene
    try:
        plate = scene.sim.data.body_xpos[scene.base.obj_body_id["plate_1"]].copy()
        info = _move(env, plate + [0, 0, 0.03], -1, steps=120)
        assert info["stages_reached"][0] and info["stage"] == 1
        front = scene.sim.data.get_site_xpos("main_table_stove_front_region").copy()
        joint = scene.base.objects_dict["plate_1"].joints[-1]
        pose = scene.sim.data.get_joint_qpos(joint).copy()
        _move(env, _eef(env) + [0, 0, 0.15], -1)
        pose[:3] = front + [0, 0, 0.01]
        _set_joint(env, joint, pose)
        for _ in range(5):
            *_, info = env.step(np.zeros(7))
        assert info["stage"] == 2 and info["is_success"]
    finally:
        env.close()


def test_grasp_check_is_robosuites_on_every_step_of_expert_episodes():
    """``LiberoScene.is_grasped`` (geom-id sets over the contact arrays) answers as robosuite's grasp check.

    robosuite's ``_check_grasp``: ``check_contact`` of each finger pad's geoms with the object's contact geoms.
    """
    from mugil_envs.expert import run_episode

    checked = held = 0
    for suite, task_id in (("LIBERO-Object", 0), ("LIBERO-10", 3)):
        env = gym.make(f"MuGIL/{suite}", task_id=task_id, obs_mode="state")
        try:
            for _ in run_episode(env, init_state=0):
                scene = env.unwrapped.scene
                base = scene.base
                pads = base.robots[0].gripper.important_geoms
                for name, obj in base.objects_dict.items():
                    expected = all(
                        base.check_contact(pads[side], obj.contact_geoms)
                        for side in ("left_fingerpad", "right_fingerpad")
                    )
                    assert scene.is_grasped(name) == expected, (suite, name)
                    checked, held = checked + 1, held + expected
        finally:
            env.close()
    assert checked > 500 and held > 50  # the episodes grasp, and the check saw it


def test_skipping_latched_stages_reports_what_evaluating_every_predicate_reports():
    """The tracker evaluates only the predicates that can change its report; a full evaluation agrees on every step.

    An expert episode (which walks the stages) followed by random actions (which undo some of them).
    """
    from mugil_envs.expert import run_episode

    env = gym.make("MuGIL/LIBERO-10", task_id=3, obs_mode="state").unwrapped
    try:
        tracker = None
        reached, depth, steps = [], 0, 0
        rng = np.random.default_rng(0)
        episode = run_episode(env, init_state=1)
        for step, (_, action, _, _, info) in enumerate(episode):
            if tracker is None:
                tracker = env.tracker
                reached, depth = [False] * tracker.plan.num_stages, 0
            success = info["is_success"]
            holds = [success or tracker.holds(s) for s in tracker.plan.stages]
            reached = [r or h for r, h in zip(reached, holds, strict=True)]
            while depth < len(holds) and holds[depth]:
                depth += 1
            assert (info["stages_reached"], info["stage"]) == (reached, depth), f"step {step}"
            steps += 1
            if step == 150 or action is None:
                break
        assert 2 <= depth < tracker.plan.num_stages, "the expert part should pass some stages but not all"
        for step in range(100):
            *_, info = env.step(rng.uniform(-1, 1, 7))
            holds = [info["is_success"] or tracker.holds(s) for s in tracker.plan.stages]
            reached = [r or h for r, h in zip(reached, holds, strict=True)]
            while depth < len(holds) and holds[depth]:
                depth += 1
            assert (info["stages_reached"], info["stage"]) == (reached, depth), f"random step {step}"
        assert steps > 100
    finally:
        env.close()
